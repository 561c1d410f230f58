// synth may include measure, automaton and the private util.
#include <vector>
#include "musel/measure/measure.hpp"
#include "util/random.hpp"
