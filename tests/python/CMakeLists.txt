# The Python client (client/python): installed into a venv by the first test,
# then its pytest suite against real depth_server processes. Debian's python3
# (python3-grpcio, -protobuf, -numpy, -pytest, -opencv), not whichever
# python3 comes first in PATH.
set(DEPTH_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with Debian's packages, for the Python client's tests")
set(PY_CLIENT_DIR ${CMAKE_CURRENT_BINARY_DIR}/python_client)

add_test(NAME python_client_install COMMAND ${CMAKE_COMMAND}
  -DPYTHON=${DEPTH_PYTHON} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DWORK_DIR=${PY_CLIENT_DIR}
  -P ${CMAKE_CURRENT_SOURCE_DIR}/install_venv.cmake)
set_tests_properties(python_client_install PROPERTIES TIMEOUT 300 FIXTURES_SETUP python_client)

set(pytest_env
  DEPTH_SERVER=$<TARGET_FILE:depth_server>
  DEPTHCTL=$<TARGET_FILE:depthctl>
  DEPTH_SOURCE_DIR=${PROJECT_SOURCE_DIR}
  DEPTH_SHARED_DIR=${PROJECT_SOURCE_DIR}/../shared
  PYTHONDONTWRITEBYTECODE=1)
# test_calibration_e2e.py needs the server-side rectification (issue 16).
add_test(NAME python_client_pytest
  COMMAND ${PY_CLIENT_DIR}/venv/bin/python -m pytest -q -p no:cacheprovider
    --ignore=${CMAKE_CURRENT_SOURCE_DIR}/test_calibration_e2e.py ${CMAKE_CURRENT_SOURCE_DIR}
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
add_test(NAME python_client_calibration_e2e
  COMMAND ${PY_CLIENT_DIR}/venv/bin/python -m pytest -q -p no:cacheprovider
    ${CMAKE_CURRENT_SOURCE_DIR}/test_calibration_e2e.py
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(python_client_pytest python_client_calibration_e2e PROPERTIES
  ENVIRONMENT "${pytest_env}" FIXTURES_REQUIRED python_client TIMEOUT 900)
