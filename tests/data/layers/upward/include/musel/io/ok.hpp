// io may include synth: allowed.
#include "musel/synth/supervisor.hpp"
