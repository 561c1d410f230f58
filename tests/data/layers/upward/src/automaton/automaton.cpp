// An automaton that reaches up into the DCM: the layering check must refuse it.
#include "musel/automaton/automaton.hpp"
#include "musel/dcm/server.hpp"
