add_executable(musel_cli
  main.cpp
  common.cpp
  cmd_measure.cpp
  cmd_model.cpp
  cmd_synthesize.cpp
  cmd_compare.cpp
  cmd_export.cpp
  cmd_robot.cpp
  cmd_paper.cpp
  cmd_serve.cpp
  cmd_testbed.cpp
)
set_target_properties(musel_cli PROPERTIES OUTPUT_NAME musel)
target_link_libraries(musel_cli PRIVATE musel::testbed CLI11::CLI11 nlohmann_json::nlohmann_json
                                        fmt::fmt)
install(TARGETS musel_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
