find_package(GTest REQUIRED)
include(GoogleTest)

# Where tests find shipped examples and the read-only shared/ folder beside the checkout.
set(MUSEL_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "The shared/ folder")

function(musel_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE musel::musel GTest::gtest GTest::gtest_main
                                        nlohmann_json::nlohmann_json fmt::fmt)
  # Tests name only the options they set ({.port = 0}): C++20's designated initializers, which
  # GCC's -Wextra would flag member by member.
  target_compile_options(${name} PRIVATE ${MUSEL_WARNINGS} -Wno-missing-field-initializers)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    MUSEL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    MUSEL_SHARED_DIR="${MUSEL_SHARED_DIR}"
    MUSEL_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

musel_add_test(test_automaton test_automaton.cpp)
musel_add_test(test_compose test_compose.cpp)
musel_add_test(test_supcon test_supcon.cpp)

# The installed package works from another project.
add_test(NAME install_consumer
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -DSCRATCH=${CMAKE_CURRENT_BINARY_DIR}/consumer-scratch
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/check_install.cmake)
set_tests_properties(install_consumer PROPERTIES TIMEOUT 300 RUN_SERIAL TRUE)

# Golden CLI cases: tests/cli/cases/<name>.cmd holds the arguments; .stdout, .stderr and
# .exit the expected results (regenerate with MUSEL_UPDATE_GOLDEN=1 ctest -R cli_).
if(TARGET musel_cli)
  file(GLOB golden_cases CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/cases/*.cmd)
  foreach(case_file ${golden_cases})
    get_filename_component(case ${case_file} NAME_WE)
    get_filename_component(case_dir ${case_file} DIRECTORY)
    # The robot's commands exist only with musel::robot.
    file(READ ${case_file} case_args)
    if(NOT MUSEL_BUILD_ROBOT AND case_args MATCHES "^(simulate|evaluate|paper|robot) ")
      continue()
    endif()
    add_test(NAME cli_${case}
             COMMAND ${CMAKE_COMMAND} -DMUSEL=$<TARGET_FILE:musel_cli> -DCASE=${case_dir}/${case}
                     -DWORKDIR=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_golden.cmake)
  endforeach()
endif()
# Every numeric option of every command: a range in --help, -1 and huge values refused (exit 2,
# one line), the ends of the range accepted.
if(TARGET musel_cli)
  find_package(Python3 COMPONENTS Interpreter REQUIRED)
  add_test(NAME cli_numeric_options
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_numeric_options.py
                   $<TARGET_FILE:musel_cli>)
  set_tests_properties(cli_numeric_options PROPERTIES TIMEOUT 600)
  # With --json, a failure is one JSON object on stdout too, for every command that has --json.
  add_test(NAME cli_json_failures
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_json_failures.py
                   $<TARGET_FILE:musel_cli> ${PROJECT_SOURCE_DIR})
  set_tests_properties(cli_json_failures PROPERTIES TIMEOUT 600)
  # SIGTERM during a write leaves no temporary; kill -9's is swept by the next write.
  add_test(NAME cli_signal_temporaries
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_signal_temporaries.sh
                   $<TARGET_FILE:musel_cli> ${CMAKE_CURRENT_BINARY_DIR}/signal-scratch)
  set_tests_properties(cli_signal_temporaries PROPERTIES TIMEOUT 300)
  # --max-states stops a product with a located error; progress only on a terminal.
  add_test(NAME cli_progress_and_limits
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_progress_and_limits.py
                   $<TARGET_FILE:musel_cli> ${CMAKE_CURRENT_BINARY_DIR}/progress-scratch)
  set_tests_properties(cli_progress_and_limits PROPERTIES TIMEOUT 300)
  # Read-only targets, kept modes, links, output = input, pipes and the input size limit.
  add_test(NAME cli_binary_plant
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_binary_plant.sh
                   $<TARGET_FILE:musel_cli> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/binary-plant-cli-scratch)
  set_tests_properties(cli_binary_plant PROPERTIES TIMEOUT 300)

  add_test(NAME cli_output_files
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_output_files.sh
                   $<TARGET_FILE:musel_cli> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/output-files-scratch)
endif()
musel_add_test(test_synth test_synth.cpp)
musel_add_test(test_prism test_prism.cpp)
musel_add_test(test_reachability test_reachability.cpp)
musel_add_test(test_gen test_gen.cpp)
musel_add_test(test_faudes_corpus test_faudes_corpus.cpp)
musel_add_test(test_model_yaml test_model_yaml.cpp)
# The streaming readers against the yaml-cpp reader they replaced (support/model_yaml_cpp.cpp).
musel_add_test(test_model_readers test_model_readers.cpp support/model_yaml_cpp.cpp)
target_link_libraries(test_model_readers PRIVATE yaml-cpp)
musel_add_test(test_costs test_costs.cpp)
musel_add_test(test_dot test_dot.cpp)
musel_add_test(test_robot_models test_robot_models.cpp)
musel_add_test(test_identify test_identify.cpp)
musel_add_test(test_measure test_measure.cpp)
if(OpenMP_CXX_FOUND)
  target_link_libraries(test_measure PRIVATE OpenMP::OpenMP_CXX)  # the thread-count test
endif()
musel_add_test(test_generate test_generate.cpp)
musel_add_test(test_binary_plant test_binary_plant.cpp)
target_link_libraries(test_binary_plant PRIVATE ZLIB::ZLIB)
musel_add_test(test_dcm test_dcm.cpp)
musel_add_test(test_adapt test_adapt.cpp)
musel_add_test(test_auth test_auth.cpp)
musel_add_test(test_dcm_load test_dcm_load.cpp)
musel_add_test(test_dcm_limits test_dcm_limits.cpp)
musel_add_test(test_dcm_log test_dcm_log.cpp)
musel_add_test(test_dcm_fleet_load test_dcm_fleet_load.cpp)
musel_add_test(test_http_view test_http_view.cpp)
target_link_libraries(test_http_view PRIVATE PkgConfig::HTTPLIB)
musel_add_test(test_util test_util.cpp)
musel_add_test(test_online test_online.cpp)
musel_add_test(test_journal test_journal.cpp)

# The README's sample output is the golden one.
add_test(NAME readme_sample
         COMMAND ${CMAKE_COMMAND} -DREADME=${PROJECT_SOURCE_DIR}/README.md
                 -DGOLDEN=${CMAKE_CURRENT_SOURCE_DIR}/cli/cases/measure_text.stdout
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/readme_sample.cmake)

# The include layering of docs/architecture.md (scripts/check_layers.py).
find_package(Python3 COMPONENTS Interpreter REQUIRED)
add_test(NAME include_layering COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_layers.py)
# ... and the check itself refuses an upward and a sideways include and accepts a clean tree
# (tests/data/layers/).
foreach(tree upward sideways clean)
  add_test(NAME include_layering_check_${tree}
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_layers.py
                   --root ${CMAKE_CURRENT_SOURCE_DIR}/data/layers/${tree})
endforeach()
set_tests_properties(include_layering_check_upward PROPERTIES PASS_REGULAR_EXPRESSION
  "src/automaton/automaton.cpp:3: folder 'automaton' \\(layer 2\\) includes 'musel/dcm/server.hpp' of folder 'dcm' \\(layer 8\\): upward")
set_tests_properties(include_layering_check_sideways PROPERTIES PASS_REGULAR_EXPRESSION
  "includes 'musel/supcon/supcon.hpp' of folder 'supcon' \\(layer 3\\): sideways")
set_tests_properties(include_layering_check_clean PROPERTIES PASS_REGULAR_EXPRESSION
  "every include goes down the layers")

# The tests of the paper's application (musel::robot).
if(MUSEL_BUILD_ROBOT)
  function(musel_add_robot_test name)
    musel_add_test(${name} ${ARGN})
    target_link_libraries(${name} PRIVATE musel::robot)
  endfunction()
  musel_add_robot_test(test_sim test_sim.cpp)
  musel_add_robot_test(test_qlearning test_qlearning.cpp)
  musel_add_robot_test(test_paper test_paper.cpp)
  musel_add_robot_test(test_enki test_enki.cpp)
  musel_add_robot_test(test_testbed test_testbed.cpp)
  # The live view's arena: poses over the protocol, /api/arena, the test bed's view.
  musel_add_robot_test(test_live_arena test_live_arena.cpp)
  target_link_libraries(test_live_arena PRIVATE PkgConfig::HTTPLIB)
  musel_add_robot_test(test_experiment_adapt test_experiment_adapt.cpp)
  # TLS end to end (a fleet's missions over TLS); its certificates are made with OpenSSL.
  musel_add_robot_test(test_tls test_tls.cpp)
  target_link_libraries(test_tls PRIVATE OpenSSL::SSL OpenSSL::Crypto)
endif()

# The DCM and the robot as two processes on loopback, killed DCM included (tests/loopback/).
if(TARGET musel_cli AND MUSEL_BUILD_ROBOT)
  add_test(NAME loopback_serve_and_robot
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/loopback/serve_and_robot.sh
                   $<TARGET_FILE:musel_cli> ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/loopback-scratch)
  set_tests_properties(loopback_serve_and_robot PROPERTIES TIMEOUT 180)
endif()

# The live view in headless Chromium (web/test/, docs/live-view.md): musel serve --http with two
# simulated robots, the page checked against the DCM's answers; skipped without Chromium
# (exit 77), failed under CI.
if(TARGET musel_cli AND TARGET musel_view_bundle)
  add_test(NAME web_live_view
           COMMAND ${MUSEL_NODE} ${PROJECT_SOURCE_DIR}/web/test/live_view.test.mjs
                   --musel $<TARGET_FILE:musel_cli> --source ${PROJECT_SOURCE_DIR}
                   --modules ${MUSEL_VIEW_NODE_MODULES} --out ${CMAKE_CURRENT_BINARY_DIR}/web-live-view)
  set_tests_properties(web_live_view PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()
# The arena canvas in headless Chromium (web/test/live_arena.test.mjs): a DCM with the view and
# the shipped arena (web_arena_server, since musel serve has no arena), robots sending poses.
if(TARGET musel_view_assets AND MUSEL_BUILD_ROBOT)
  add_executable(web_arena_server web_arena_server.cpp)
  target_link_libraries(web_arena_server PRIVATE musel::robot musel::musel musel_view_assets)
  target_compile_options(web_arena_server PRIVATE ${MUSEL_WARNINGS} -Wno-missing-field-initializers)
  add_test(NAME web_live_arena
           COMMAND ${MUSEL_NODE} ${PROJECT_SOURCE_DIR}/web/test/live_arena.test.mjs
                   --server $<TARGET_FILE:web_arena_server> --source ${PROJECT_SOURCE_DIR}
                   --modules ${MUSEL_VIEW_NODE_MODULES} --out ${CMAKE_CURRENT_BINARY_DIR}/web-live-arena)
  set_tests_properties(web_live_arena PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77)
endif()
if(TARGET musel_view_bundle)
  add_test(NAME web_sse_parser COMMAND ${MUSEL_NODE} ${PROJECT_SOURCE_DIR}/web/test/sse.test.mjs)
endif()
# The PETSc engines (MUSEL_WITH_PETSC) on 1, 2 and 3 MPI ranks, against the single-machine
# solvers (tests/test_distributed.cpp).
if(TARGET musel_distributed)
  add_executable(test_distributed test_distributed.cpp)
  target_link_libraries(test_distributed PRIVATE musel::distributed musel::musel GTest::gtest
                                                 MPI::MPI_CXX fmt::fmt)
  target_compile_options(test_distributed PRIVATE ${MUSEL_WARNINGS})
  target_include_directories(test_distributed PRIVATE ${PROJECT_SOURCE_DIR}/src
                                                      ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(test_distributed PRIVATE
    MUSEL_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    MUSEL_SHARED_DIR="${MUSEL_SHARED_DIR}"
    MUSEL_BINARY_DIR="${PROJECT_BINARY_DIR}")
  foreach(ranks 1 2 3)
    add_test(NAME distributed_petsc_np${ranks}
             COMMAND ${MUSEL_MPIEXEC} --allow-run-as-root --oversubscribe -n ${ranks}
                     $<TARGET_FILE:test_distributed>)
    set_tests_properties(distributed_petsc_np${ranks} PROPERTIES TIMEOUT 300 PROCESSORS ${ranks}
                         ENVIRONMENT "OMPI_MCA_rmaps_base_oversubscribe=1;OMPI_MCA_mpi_yield_when_idle=1;OMP_NUM_THREADS=1")
  endforeach()
endif()
# The command line's --engine petsc / --engine mpi: against the local engine under mpirun -n 2,
# or, in a build without MUSEL_WITH_PETSC, exit 2 naming the option (make test-core).
if(TARGET musel_cli)
  if(TARGET musel_distributed)
    add_test(NAME cli_petsc_engine
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_petsc_engine.py
                     present $<TARGET_FILE:musel_cli> ${MUSEL_MPIEXEC})
    set_tests_properties(cli_petsc_engine PROPERTIES TIMEOUT 300 PROCESSORS 2)
  else()
    add_test(NAME cli_petsc_engine
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/cli/check_petsc_engine.py
                     absent $<TARGET_FILE:musel_cli>)
  endif()
endif()
