# Tests for server/, one folder per layer; each links only its layer.
add_subdirectory(scheduling)
add_subdirectory(codec)
add_subdirectory(engines)
add_subdirectory(service)
