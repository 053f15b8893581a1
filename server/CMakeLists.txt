# The server in rooms, each its own library, used in one direction (top to
# bottom):
#   app          composition root: DepthServer, main.cc, building the engines
#   service      the gRPC edge: calls, streams, metrics, credentials
#   models       the model repository: versions by name, reloads, leases
#   codec        requests in, jobs out, responses back (proto messages)
#   scheduling   batching pools, the two-stage pipeline, admission, executor
#   engines      the engines: SGBM, Stereo Anywhere, Depth Anything v2, and
#                their memory and iteration-cost models (LibTorch here only)
#   engine_api   the seam: engine interfaces and typed compute options
#   base         generic helpers: clock, LRU cache, resolution key
# scheduling/ and engines/ meet only at engine_api/. Only service/ and app/
# include gRPC; only engines/ and app/'s engine builder link LibTorch.
add_subdirectory(base)
add_subdirectory(engine_api)
add_subdirectory(engines)
add_subdirectory(scheduling)
add_subdirectory(codec)
add_subdirectory(models)
add_subdirectory(service)
add_subdirectory(app)
