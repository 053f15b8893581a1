# Tests for deploy/: Prometheus rules and config, Kubernetes manifests, the
# metrics scrape by a real Prometheus, and round_robin over three replicas.
set(DEPLOY_TEST_DIR ${CMAKE_CURRENT_SOURCE_DIR})
set(PROMETHEUS_DIR ${PROJECT_SOURCE_DIR}/deploy/prometheus)

find_program(DEPTH_PROMTOOL promtool)
if(DEPTH_PROMTOOL)
  add_test(NAME deploy_promtool_check_rules
           COMMAND ${DEPTH_PROMTOOL} check rules ${PROMETHEUS_DIR}/depth_rules.yml)
  add_test(NAME deploy_promtool_check_config
           COMMAND ${DEPTH_PROMTOOL} check config ${PROMETHEUS_DIR}/prometheus.yml)
  add_test(NAME deploy_promtool_test_rules
           COMMAND ${DEPTH_PROMTOOL} test rules depth_rules_test.yml
           WORKING_DIRECTORY ${DEPLOY_TEST_DIR})
else()
  message(WARNING "promtool not found (Debian's prometheus): the Prometheus rule tests are not registered")
endif()

# Debian's python3 (python3-yaml), not whichever python3 comes first in PATH.
add_test(NAME deploy_k8s_manifests
         COMMAND /usr/bin/python3 ${DEPLOY_TEST_DIR}/k8s_manifests_test.py ${PROJECT_SOURCE_DIR})

foreach(script prometheus_scrape replicas)
  add_test(NAME deploy_${script}
           COMMAND bash ${DEPLOY_TEST_DIR}/${script}_test.sh
                   $<TARGET_FILE:depth_server> $<TARGET_FILE:depthctl> ${PROJECT_SOURCE_DIR})
  set_tests_properties(deploy_${script} PROPERTIES TIMEOUT 300 SKIP_REGULAR_EXPRESSION "SKIP:")
endforeach()
# Three servers and a bench client: keep the other test slot free.
set_tests_properties(deploy_replicas PROPERTIES PROCESSORS 2)
