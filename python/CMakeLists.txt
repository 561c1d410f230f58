# The Python module `musel` (docs/python.md): a pybind11 extension, musel._core, over the same
# library calls as the command line, and a small pure-Python package around it. The build tree
# holds an importable copy in ${CMAKE_BINARY_DIR}/python (PYTHONPATH=build/python); `cmake
# --install` puts the package into the interpreter's site-packages (sysconfig's platlib).

# No link-time optimisation (pybind11's default in Release): it doubles the module's link time on
# a 2-core machine for no measurable gain in bindings that only forward calls.
set(CMAKE_INTERPROCEDURAL_OPTIMIZATION OFF)

set(MUSEL_PYTHON_DIR ${CMAKE_BINARY_DIR}/python)
set(MUSEL_PYTHON_PACKAGE ${MUSEL_PYTHON_DIR}/musel)

pybind11_add_module(musel_python MODULE
  src/module.cpp
  src/automaton.cpp
  src/algorithms.cpp
  src/dcm.cpp
)
set_target_properties(musel_python PROPERTIES OUTPUT_NAME _core
                                              LIBRARY_OUTPUT_DIRECTORY ${MUSEL_PYTHON_PACKAGE})
target_compile_options(musel_python PRIVATE ${MUSEL_WARNINGS})
target_link_libraries(musel_python PRIVATE musel::musel nlohmann_json::nlohmann_json)
if(MUSEL_BUILD_ROBOT)
  target_sources(musel_python PRIVATE src/robot.cpp)
  target_link_libraries(musel_python PRIVATE musel::robot)
  target_compile_definitions(musel_python PRIVATE MUSEL_WITH_ROBOT=1)
endif()

# The pure-Python part, copied beside the extension so that the build tree is importable.
set(MUSEL_PYTHON_FILES __init__.py _errors.py dcm.py __init__.pyi dcm.pyi py.typed)
set(copied)
foreach(f ${MUSEL_PYTHON_FILES})
  add_custom_command(OUTPUT ${MUSEL_PYTHON_PACKAGE}/${f}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different
                             ${CMAKE_CURRENT_SOURCE_DIR}/musel/${f} ${MUSEL_PYTHON_PACKAGE}/${f}
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/musel/${f}
                     COMMENT "python: musel/${f}")
  list(APPEND copied ${MUSEL_PYTHON_PACKAGE}/${f})
endforeach()
add_custom_target(musel_python_files ALL DEPENDS ${copied})
add_dependencies(musel_python musel_python_files)

# Installation into site-packages: sysconfig's platlib, relative to the install prefix when it
# lies under it (Debian: /usr/local/lib/python3.11/dist-packages under /usr/local), so that
# `cmake --install build --prefix P` puts the package under P too.
if(NOT DEFINED MUSEL_PYTHON_INSTALL_DIR)
  execute_process(
    COMMAND ${Python_EXECUTABLE} -c "import sysconfig; print(sysconfig.get_path('platlib'))"
    OUTPUT_VARIABLE platlib OUTPUT_STRIP_TRAILING_WHITESPACE)
  file(RELATIVE_PATH relative ${CMAKE_INSTALL_PREFIX} ${platlib})
  if(relative MATCHES "^\\.\\.")
    set(relative ${platlib})
  endif()
  set(MUSEL_PYTHON_INSTALL_DIR ${relative} CACHE STRING
      "Where cmake --install puts the Python package (relative: under the prefix)")
endif()
install(TARGETS musel_python LIBRARY DESTINATION ${MUSEL_PYTHON_INSTALL_DIR}/musel)
foreach(f ${MUSEL_PYTHON_FILES})
  install(FILES musel/${f} DESTINATION ${MUSEL_PYTHON_INSTALL_DIR}/musel)
endforeach()

# The tests: pytest through ctest, one ctest per test file (so `ctest -j2` runs them side by
# side), and the example script of examples/python/.
if(MUSEL_BUILD_TESTS)
  set(env
      "PYTHONPATH=${MUSEL_PYTHON_DIR}"
      "PYTHONDONTWRITEBYTECODE=1"
      "MUSEL_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  if(TARGET musel_cli)
    list(APPEND env "MUSEL_CLI=$<TARGET_FILE:musel_cli>")
  endif()
  file(GLOB test_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.py)
  foreach(file ${test_files})
    get_filename_component(stem ${file} NAME_WE)
    string(REGEX REPLACE "^test_" "" stem ${stem})
    add_test(NAME python_${stem}
             COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${file}
             WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(python_${stem} PROPERTIES ENVIRONMENT "${env}" TIMEOUT 300)
  endforeach()
  add_test(NAME python_example
           COMMAND ${Python_EXECUTABLE} ${PROJECT_SOURCE_DIR}/examples/python/session.py
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_example PROPERTIES ENVIRONMENT "${env}" TIMEOUT 120)
  # The installed package imports from the prefix alone (when it goes under the prefix).
  if(NOT IS_ABSOLUTE "${MUSEL_PYTHON_INSTALL_DIR}")
    add_test(NAME python_install
             COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR}
                     -DSCRATCH=${CMAKE_CURRENT_BINARY_DIR}/install-scratch
                     -DPYTHON=${Python_EXECUTABLE} -DSITE=${MUSEL_PYTHON_INSTALL_DIR}
                     -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                     -P ${CMAKE_CURRENT_SOURCE_DIR}/tests/check_install.cmake)
    set_tests_properties(python_install PROPERTIES TIMEOUT 300)
  endif()
  # docs/python.md is a doctest: its worked session must print what the page says.
  add_test(NAME python_docs
           COMMAND ${Python_EXECUTABLE} -m doctest -o ELLIPSIS -o NORMALIZE_WHITESPACE
                   ${PROJECT_SOURCE_DIR}/docs/python.md
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_docs PROPERTIES ENVIRONMENT "${env}" TIMEOUT 120)
endif()
