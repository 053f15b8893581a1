# cmake -DPYTHON=... -DSOURCE_DIR=... -DWORK_DIR=... -P install_venv.cmake
# Installs the Python client as its README says, offline, into a fresh venv
# that sees Debian's packages, from a copy of the repository's client/python
# and proto/ (the build finds ../../proto relative to the package source, and
# the version in ../../CMakeLists.txt).
function(run)
  execute_process(COMMAND ${ARGV} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${ARGV} failed (${rc}):\n${out}")
  endif()
endfunction()

file(REMOVE_RECURSE ${WORK_DIR})
file(COPY ${SOURCE_DIR}/proto ${SOURCE_DIR}/CMakeLists.txt DESTINATION ${WORK_DIR}/src)
file(COPY ${SOURCE_DIR}/client/python DESTINATION ${WORK_DIR}/src/client
  PATTERN build EXCLUDE PATTERN *.egg-info EXCLUDE PATTERN __pycache__ EXCLUDE)
run(${PYTHON} -m venv --system-site-packages ${WORK_DIR}/venv)
run(${WORK_DIR}/venv/bin/pip install --no-build-isolation --no-deps --no-index
    ${WORK_DIR}/src/client/python)
run(${WORK_DIR}/venv/bin/python -c "import depth_client, depth_client.aio")
