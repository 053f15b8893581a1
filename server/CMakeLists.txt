# The server in four layers, each its own library, used in one direction:
#   service -> codec -> scheduling -> engine seam <- engines
# engines/ implements the seam and uses scheduling's caches and budgets;
# service/ wires everything. Only service/ includes gRPC, only engines/ LibTorch.
add_subdirectory(engines)
add_subdirectory(scheduling)
add_subdirectory(codec)
add_subdirectory(service)
