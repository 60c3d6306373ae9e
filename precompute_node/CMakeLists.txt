# precompute_node: the service that precomputes R's G-buffers and streams them to
# interact_node. It is built with the two-process work; nothing here yet.
