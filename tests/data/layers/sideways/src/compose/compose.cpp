// compose and supcon share a layer: a sideways include is refused.
#include "musel/supcon/supcon.hpp"
