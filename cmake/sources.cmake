# The library's sources, one folder per concept (see include/musel/).
set(MUSEL_SOURCES
  src/error.cpp
  src/automaton/event_table.cpp
  src/automaton/automaton.cpp
  src/compose/compose.cpp
  src/compose/reachability.cpp
  src/supcon/supcon.cpp
  src/measure/measure.cpp
  src/measure/monte_carlo.cpp
  src/generate/generate.cpp
  src/io/model_yaml.cpp
  src/io/yaml_fields.cpp
  src/io/costs_csv.cpp
  src/io/plant.cpp
  src/io/write.cpp
  src/io/gen.cpp
  src/io/dot.cpp
  src/synth/supervisor.cpp
  src/synth/synthesize.cpp
  src/io/prism.cpp
  src/sim/scenario.cpp
  src/sim/policy.cpp
  src/sim/simulator.cpp
  src/sim/evaluate.cpp
  src/identify/traces.cpp
  src/identify/identify.cpp
  src/learn/qlearning.cpp
  src/dcm/session.cpp
  src/dcm/protocol.cpp
  src/dcm/server.cpp
  src/dcm/client.cpp
)

# The test bed and the experiments (musel::testbed): the Enki arena, robots against the DCM
# over TCP, and the paper's experiment end to end. Separate from the core library because it
# needs a physics simulator (Enki, GPL-2+) that a supervisor running on a robot does not.
set(MUSEL_TESTBED_SOURCES
  src/enki/arena.cpp
  src/enki/world.cpp
  src/enki/runner.cpp
  src/enki/snapshot.cpp
  src/testbed/testbed.cpp
  src/report/gnuplot.cpp
  src/report/paper.cpp
)
