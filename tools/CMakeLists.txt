# The live view's page, embedded (cmake/embed_assets.cmake): musel::view_assets() in a
# generated .cpp, rebuilt when the bundle changes. Tests that serve the page link it too.
set(view_assets_cpp ${CMAKE_CURRENT_BINARY_DIR}/view_assets.cpp)
add_custom_command(
  OUTPUT ${view_assets_cpp}
  COMMAND ${CMAKE_COMMAND} -DVIEW_DIR=${MUSEL_VIEW_DIR} -DOUT=${view_assets_cpp} -P
          ${PROJECT_SOURCE_DIR}/cmake/embed_assets.cmake
  DEPENDS ${MUSEL_VIEW_DIR}/index.html ${MUSEL_VIEW_DIR}/app.js ${MUSEL_VIEW_DIR}/app.css
          musel_view_bundle ${PROJECT_SOURCE_DIR}/cmake/embed_assets.cmake
  COMMENT "Embedding the live view's page"
  VERBATIM)
add_library(musel_view_assets STATIC ${view_assets_cpp})
target_include_directories(musel_view_assets PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(musel_view_assets PUBLIC musel::musel)

# The musel command line: one file per command group, options -> one library call -> print.
# Without MUSEL_BUILD_ROBOT it has the toolkit's commands only (no simulate, evaluate, paper,
# robot).
add_executable(musel_cli
  main.cpp
  common.cpp
  progress.cpp
  cmd_measure.cpp
  cmd_model.cpp
  cmd_synthesize.cpp
  cmd_compare.cpp
  cmd_export.cpp
  cmd_identify.cpp
  cmd_serve.cpp
  engine_petsc.cpp
  cmd_generate.cpp
)
set_target_properties(musel_cli PROPERTIES OUTPUT_NAME musel)
target_compile_options(musel_cli PRIVATE ${MUSEL_WARNINGS})
target_link_libraries(musel_cli PRIVATE musel::musel musel_view_assets CLI11::CLI11 nlohmann_json::nlohmann_json
                                        fmt::fmt)
if(MUSEL_BUILD_ROBOT)
  target_sources(musel_cli PRIVATE cmd_robot.cpp cmd_paper.cpp cmd_testbed.cpp)
  target_link_libraries(musel_cli PRIVATE musel::robot)
  target_compile_definitions(musel_cli PRIVATE MUSEL_WITH_ROBOT=1)
endif()
if(TARGET musel_distributed)
  target_link_libraries(musel_cli PRIVATE musel::distributed)
  target_compile_definitions(musel_cli PRIVATE MUSEL_WITH_PETSC=1)
endif()
install(TARGETS musel_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
