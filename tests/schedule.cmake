# Read by ctest after the discovered tests. ctest -j starts tests in descending COST
# (without CTestCostData, as on a fresh clone); the chaos soak runs for minutes, and
# started late it runs alone at the end instead of beside the others.
set_tests_properties(Chaos.SoakWithKillsRestartsLinkCutsAndMalformedMessages PROPERTIES COST 1000000)
# Real time over a precompute node, asserting what the timing allows (states asked ahead
# of the camera, warps from them): the two processes want both cores, as on devices of
# their own; beside another test under ctest -j2 (asan's slowest) the node's G-buffers
# came too late to be asked ahead of, and the test failed where alone it passes.
set_tests_properties(WarpSession.APredictedSourceIsAskedForAndUsed PROPERTIES PROCESSORS 2)
