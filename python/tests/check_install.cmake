# `cmake --install` into a scratch prefix, then `import musel` from there alone (ctest
# python_install). -DBUILD_DIR=<musel build> -DSCRATCH=<folder> -DPYTHON=<interpreter>
# -DSITE=<the package folder, relative to the prefix> -DSOURCE_DIR=<musel source>
file(REMOVE_RECURSE "${SCRATCH}")
execute_process(COMMAND ${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${SCRATCH}/prefix"
                RESULT_VARIABLE code OUTPUT_QUIET ERROR_VARIABLE err)
if(NOT code EQUAL 0)
  message(FATAL_ERROR "cmake --install failed: ${err}")
endif()
set(site "${SCRATCH}/prefix/${SITE}")
foreach(f musel/__init__.py musel/__init__.pyi musel/dcm.pyi musel/py.typed)
  if(NOT EXISTS "${site}/${f}")
    message(FATAL_ERROR "not installed: ${site}/${f}")
  endif()
endforeach()
execute_process(
  COMMAND ${CMAKE_COMMAND} -E env --unset=PYTHONPATH PYTHONPATH=${site} PYTHONDONTWRITEBYTECODE=1
          ${PYTHON} -c "import musel, sys; assert musel.__file__.startswith(sys.argv[1]), musel.__file__; r = musel.measure(musel.read(sys.argv[2])); assert abs(r.mu[0] - 15/77) < 1e-15; print('installed musel works:', musel.__file__)" "${site}" "${SOURCE_DIR}/examples/three-state-machine.yaml"
  WORKING_DIRECTORY "${SCRATCH}"  # not the build tree's python/, which holds a musel too
  RESULT_VARIABLE code OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT code EQUAL 0)
  message(FATAL_ERROR "import from ${site} failed:\n${out}${err}")
endif()
message(STATUS "${out}")
