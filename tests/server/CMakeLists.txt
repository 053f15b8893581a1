# Tests for server/, one folder per room; each links only its room.
add_subdirectory(base)
add_subdirectory(engine_api)
add_subdirectory(scheduling)
add_subdirectory(codec)
add_subdirectory(models)
add_subdirectory(engines)
add_subdirectory(service)
add_subdirectory(app)
