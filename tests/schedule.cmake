# Read by ctest after the discovered tests. ctest -j starts tests in descending COST
# (without CTestCostData, as on a fresh clone); the chaos soak runs for minutes, and
# started late it runs alone at the end instead of beside the others.
set_tests_properties(Chaos.SoakWithKillsRestartsLinkCutsAndMalformedMessages PROPERTIES COST 1000000)
