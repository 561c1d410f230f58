# A project that uses an installed musel through find_package (tested by ctest).
cmake_minimum_required(VERSION 3.20)
project(musel_consumer LANGUAGES CXX)
find_package(musel 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE musel::musel)
# The paper's application, when the package has it (musel built with MUSEL_BUILD_ROBOT).
if(TARGET musel::robot)
  add_executable(consumer_robot robot.cpp)
  target_link_libraries(consumer_robot PRIVATE musel::robot)
endif()
