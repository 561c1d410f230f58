cmake_minimum_required(VERSION 3.20)
project(musel VERSION 0.1.0 DESCRIPTION "mu-selection: supervisor synthesis by the language measure"
        LANGUAGES CXX)

if(CMAKE_CURRENT_SOURCE_DIR STREQUAL CMAKE_SOURCE_DIR)
  set(MUSEL_TOP_LEVEL ON)
else()
  set(MUSEL_TOP_LEVEL OFF)
endif()

option(MUSEL_BUILD_TOOLS "Build the musel command line tool" ${MUSEL_TOP_LEVEL})
option(MUSEL_BUILD_TESTS "Build the tests" ${MUSEL_TOP_LEVEL})
option(MUSEL_BUILD_BENCH "Build the Google Benchmark programs in bench/" OFF)
option(MUSEL_BUILD_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
option(MUSEL_BUILD_ROBOT "Build musel::robot, the paper's robot application (needs Enki)" ON)
set(MUSEL_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined")
# The Python module (python/, docs/python.md): on by default when pybind11 is found (Debian:
# pybind11-dev, python3-dev, with python3-numpy and python3-scipy at run time), against Debian's
# /usr/bin/python3 unless -DPython_EXECUTABLE=... names another interpreter. Not with sanitizers:
# an instrumented extension does not load into an uninstrumented interpreter.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python the module is built for")
endif()
find_package(Python 3.8 COMPONENTS Interpreter Development.Module QUIET)
if(Python_FOUND)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 2.6 CONFIG QUIET)
endif()
if(pybind11_FOUND AND NOT MUSEL_SANITIZE)
  set(MUSEL_PYTHON_DEFAULT ON)
else()
  set(MUSEL_PYTHON_DEFAULT OFF)
endif()
option(MUSEL_BUILD_PYTHON "Build the Python module musel (pybind11)" ${MUSEL_PYTHON_DEFAULT})

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# A default build type only for musel's own build; a parent project keeps its own choice.
if(MUSEL_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Warnings for every target of musel (libraries, tools, tests, benchmarks), not a parent's.
set(MUSEL_WARNINGS -Wall -Wextra -Wpedantic)
if(MUSEL_SANITIZE)
  add_compile_options(-fsanitize=${MUSEL_SANITIZE} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${MUSEL_SANITIZE})
endif()

include(GNUInstallDirs)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
# libyaml (Debian: libyaml-dev), the event parser of the model reader (src/io/model_libyaml.cpp).
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBYAML REQUIRED IMPORTED_TARGET yaml-0.1)
find_package(nlohmann_json 3 REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
# zlib: the crc32 of the DCM's journal records (src/dcm/journal.cpp).
find_package(ZLIB REQUIRED)
# OpenSSL (Debian: libssl-dev): SHA-256 and constant-time comparison of the DCM's tokens, and
# TLS for its connections (Asio's SSL).
find_package(OpenSSL REQUIRED)
find_package(OpenMP)
# Standalone Asio (Debian: libasio-dev), header-only, for the DCM's TCP server and client.
find_path(ASIO_INCLUDE_DIR asio.hpp)
if(NOT ASIO_INCLUDE_DIR)
  message(FATAL_ERROR "asio.hpp not found: install standalone Asio (Debian: apt-get install libasio-dev, or scripts/setup.sh)")
endif()

# cpp-httplib (Debian: libcpp-httplib-dev) for the DCM's live view (musel serve --http): a
# small, well-kept HTTP/1.1 server with a thread pool, SSE through chunked responses and
# HTTPS over OpenSSL; Debian builds it as a shared library, whose defines pkg-config gives.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

include(cmake/sources.cmake)
add_library(musel ${MUSEL_SOURCES})
add_library(musel::musel ALIAS musel)
target_include_directories(musel PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                        $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
                                 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_features(musel PUBLIC cxx_std_20)
target_compile_options(musel PRIVATE ${MUSEL_WARNINGS})
target_include_directories(musel SYSTEM PRIVATE ${ASIO_INCLUDE_DIR})
target_compile_definitions(musel PRIVATE ASIO_STANDALONE ASIO_NO_DEPRECATED)
# nlohmann_json is public: the encoders' headers return JSON values (json_fwd.hpp).
target_link_libraries(musel PUBLIC Threads::Threads nlohmann_json::nlohmann_json
                            PRIVATE Eigen3::Eigen yaml-cpp PkgConfig::LIBYAML fmt::fmt ZLIB::ZLIB
                                    OpenSSL::SSL OpenSSL::Crypto
                                    PkgConfig::HTTPLIB)
# ISA-L (Debian: libisal-dev) is optional: the binary plant reader's CRC-32 with carry-less
# multiplication, about 5 times zlib's crc32 (the same CRC; src/io/binary_plant.cpp).
find_path(ISAL_INCLUDE_DIR isa-l/crc.h)
find_library(ISAL_LIBRARY isal)
if(ISAL_INCLUDE_DIR AND ISAL_LIBRARY)
  target_include_directories(musel SYSTEM PRIVATE ${ISAL_INCLUDE_DIR})
  target_link_libraries(musel PRIVATE ${ISAL_LIBRARY})
  target_compile_definitions(musel PRIVATE MUSEL_WITH_ISAL=1)
endif()
# OpenMP is optional: with it the solvers use both cores; without, they run on one.
if(OpenMP_CXX_FOUND)
  target_link_libraries(musel PRIVATE OpenMP::OpenMP_CXX)
endif()
set_target_properties(musel PROPERTIES POSITION_INDEPENDENT_CODE ON)

# musel::distributed, the PETSc engines over MPI (src/distributed/, docs/scale.md): a library of
# its own, so musel::musel is the same with or without it. On by default when PETSc (pkg-config
# PETSc or petsc; Debian: petsc-dev, under /usr/lib/petsc) and MPI (Open MPI) are found.
find_package(PkgConfig QUIET)
# The C API from C++ (without the deprecated C++ bindings).
set(MPI_CXX_SKIP_MPICXX ON CACHE BOOL "Use the MPI C API only")
find_package(MPI QUIET COMPONENTS CXX)
if(PkgConfig_FOUND)
  pkg_check_modules(PETSC QUIET IMPORTED_TARGET PETSc)
  if(NOT PETSC_FOUND)
    pkg_check_modules(PETSC QUIET IMPORTED_TARGET petsc)
  endif()
endif()
if(PETSC_FOUND AND MPI_CXX_FOUND)
  set(MUSEL_PETSC_DEFAULT ON)
else()
  set(MUSEL_PETSC_DEFAULT OFF)
endif()
option(MUSEL_WITH_PETSC "Build musel::distributed, the PETSc engines over MPI (needs PETSc, MPI)"
       ${MUSEL_PETSC_DEFAULT})
if(MUSEL_WITH_PETSC)
  if(NOT PETSC_FOUND OR NOT MPI_CXX_FOUND)
    message(FATAL_ERROR "MUSEL_WITH_PETSC needs PETSc (pkg-config PETSc) and MPI (Debian: "
                        "apt-get install petsc-dev, or scripts/setup.sh), or configure with "
                        "-DMUSEL_WITH_PETSC=OFF")
  endif()
  find_program(MUSEL_MPIEXEC NAMES mpirun mpiexec HINTS ${MPIEXEC_EXECUTABLE})
  add_library(musel_distributed ${MUSEL_DISTRIBUTED_SOURCES})
  add_library(musel::distributed ALIAS musel_distributed)
  set_target_properties(musel_distributed PROPERTIES EXPORT_NAME distributed
                                                     POSITION_INDEPENDENT_CODE ON)
  target_include_directories(musel_distributed PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_options(musel_distributed PRIVATE ${MUSEL_WARNINGS})
  target_link_libraries(musel_distributed PUBLIC musel PRIVATE PkgConfig::PETSC MPI::MPI_CXX
                                                               fmt::fmt ZLIB::ZLIB)
endif()

# musel::robot, the paper's application over the core (cmake/sources.cmake says why apart).
# Enki (Debian libenki-dev) is the 2D physics of the arena (src/robot/enki/).
if(MUSEL_BUILD_ROBOT)
  find_path(ENKI_INCLUDE_DIR enki/PhysicalEngine.h)
  find_library(ENKI_LIBRARY enki)
  if(NOT ENKI_INCLUDE_DIR OR NOT ENKI_LIBRARY)
    message(FATAL_ERROR "Enki not found: install it (Debian: apt-get install libenki-dev, or "
                        "scripts/setup.sh), or configure with -DMUSEL_BUILD_ROBOT=OFF for the "
                        "core library alone")
  endif()
  add_library(musel_robot ${MUSEL_ROBOT_SOURCES})
  add_library(musel::robot ALIAS musel_robot)
  set_target_properties(musel_robot PROPERTIES EXPORT_NAME robot POSITION_INDEPENDENT_CODE ON)
  target_include_directories(musel_robot PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_include_directories(musel_robot SYSTEM PRIVATE ${ENKI_INCLUDE_DIR})
  target_compile_options(musel_robot PRIVATE ${MUSEL_WARNINGS})
  target_link_libraries(musel_robot PUBLIC musel PRIVATE ${ENKI_LIBRARY} yaml-cpp fmt::fmt)
endif()

if(MUSEL_BUILD_TOOLS)
  find_package(CLI11 REQUIRED)
  # The live view's page (web/, docs/live-view.md), bundled before tools/ embeds it.
  add_subdirectory(web)
  add_subdirectory(tools)
endif()
if(MUSEL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MUSEL_BUILD_PYTHON)
  if(NOT pybind11_FOUND)
    message(FATAL_ERROR "MUSEL_BUILD_PYTHON needs pybind11 and Python 3 headers (Debian: apt-get "
                        "install pybind11-dev python3-dev, or scripts/setup.sh), or configure with "
                        "-DMUSEL_BUILD_PYTHON=OFF")
  endif()
  add_subdirectory(python)
endif()
if(MUSEL_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(MUSEL_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()

# Installation: library, headers and a CMake package, so find_package(musel) works.
include(CMakePackageConfigHelpers)
set(MUSEL_INSTALLED_TARGETS musel)
if(MUSEL_BUILD_ROBOT)
  list(APPEND MUSEL_INSTALLED_TARGETS musel_robot)
endif()
install(TARGETS ${MUSEL_INSTALLED_TARGETS} EXPORT musel-targets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(MUSEL_BUILD_ROBOT)
  install(DIRECTORY include/musel DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
else()
  install(DIRECTORY include/musel DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} PATTERN robot EXCLUDE)
endif()
install(EXPORT musel-targets NAMESPACE musel:: FILE musel-targets.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/musel)
# What the package's config must find (cmake/musel-config.cmake.in).
if(BUILD_SHARED_LIBS)
  set(MUSEL_CONFIG_STATIC FALSE)
else()
  set(MUSEL_CONFIG_STATIC TRUE)
endif()
if(OpenMP_CXX_FOUND)
  set(MUSEL_CONFIG_OPENMP TRUE)
else()
  set(MUSEL_CONFIG_OPENMP FALSE)
endif()
configure_package_config_file(cmake/musel-config.cmake.in
                              ${CMAKE_CURRENT_BINARY_DIR}/musel-config.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/musel)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/musel-config-version.cmake
                                 COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/musel-config.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/musel-config-version.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/musel)
