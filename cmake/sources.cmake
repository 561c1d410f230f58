# The libraries' sources, one folder per concept (docs/architecture.md).

# musel::musel, the generic toolkit: no robot, no physics, no plotting.
set(MUSEL_SOURCES
  src/error.cpp
  src/util/files.cpp
  src/util/memory.cpp
  src/util/text.cpp
  src/util/yaml_fields.cpp
  src/automaton/event_table.cpp
  src/automaton/automaton.cpp
  src/compose/compose.cpp
  src/compose/reachability.cpp
  src/supcon/supcon.cpp
  src/measure/measure.cpp
  src/measure/monte_carlo.cpp
  src/generate/generate.cpp
  src/synth/supervisor.cpp
  src/synth/synthesize.cpp
  src/policy/policy.cpp
  src/identify/traces.cpp
  src/identify/identify.cpp
  src/identify/online.cpp
  src/learn/qlearning.cpp
  src/io/model_yaml.cpp
  src/io/model_json.cpp
  src/io/model_libyaml.cpp
  src/io/costs_csv.cpp
  src/io/plant.cpp
  src/io/write.cpp
  src/io/binary_plant.cpp
  src/io/gen.cpp
  src/io/dot.cpp
  src/io/prism.cpp
  src/io/supervisor_file.cpp
  src/io/traces.cpp
  src/io/identification.cpp
  src/io/results_json.cpp
  src/dcm/session.cpp
  src/dcm/protocol.cpp
  src/dcm/server.cpp
  src/dcm/client.cpp
  src/dcm/learner.cpp
  src/dcm/journal.cpp
  src/dcm/auth.cpp
  src/dcm/tls.cpp
  src/dcm/dcm_policy.cpp
  src/dcm/live.cpp
  src/dcm/http_view.cpp
)

# musel::robot, the paper's application: the robot's scenario and mission simulator, mission
# statistics, the Enki arena (GPL-2+ physics a supervisor on a robot does not need), the test
# bed, the experiment pipeline and the report. Built unless MUSEL_BUILD_ROBOT=OFF.
set(MUSEL_ROBOT_SOURCES
  src/robot/scenario/scenario.cpp
  src/robot/stats/stats.cpp
  src/robot/sim/simulator.cpp
  src/robot/sim/evaluate.cpp
  src/robot/enki/arena.cpp
  src/robot/enki/world.cpp
  src/robot/enki/runner.cpp
  src/robot/testbed/testbed.cpp
  src/robot/experiment/experiment.cpp
  src/robot/experiment/adaptation.cpp
  src/robot/report/gnuplot.cpp
  src/robot/report/snapshot.cpp
  src/robot/report/paper.cpp
  src/robot/report/paper_json.cpp
)

# musel::distributed, the PETSc engines (only with MUSEL_WITH_PETSC; docs/scale.md).
set(MUSEL_DISTRIBUTED_SOURCES
  src/distributed/petsc.cpp
  src/distributed/compose.cpp
  src/distributed/binary_plant_mpi.cpp
)
