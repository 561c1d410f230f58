#pragma once
// The yaml-cpp model reader from before the streaming readers (model_yaml_cpp.cpp), for tests
// that compare the two.
#include <string>

#include "musel/io/model_file.hpp"

namespace musel {
model parse_model_yaml_cpp(const std::string& text, const std::string& source);
}
