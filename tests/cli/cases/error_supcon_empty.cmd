supcon tests/cli/data/supcon-empty-plant.yaml tests/cli/data/supcon-empty-spec.yaml -o /tmp/musel-golden-never-written.yaml
