#!/usr/bin/env bash
# The runs behind the README results table: each experiment config of recipes/dqn.py with its defaults,
# one after the other (one process at a time, one torch thread), into runs/grid/<experiment>/seed<seed>.
# Then `python benchmarks/results_table.py` prints the table and copies the small artefacts to results/.
#
# Usage: bash benchmarks/paper_grid.sh [experiment:seeds ...]    e.g.  task2_static_q:0,1,2 goal_lstm:0
#        OVERRIDES="collector.total_frames=1_500_000" bash benchmarks/paper_grid.sh ...   (Hydra overrides for
#        every run; results_table.py shows them in each row's command)
# Without arguments, the whole grid in priority order. A run whose metrics.json exists is skipped.
set -euo pipefail
cd "$(dirname "$0")/.."
GRID=("$@")
if [ ${#GRID[@]} -eq 0 ]; then
  GRID=(task2_static_q:0,1,2 goal_lstm:0 goal_cnn:0 goal_mlp:0 task2_static_label:0,1,2 task2_dynamic_q:0,1,2
        task2_dynamic_label:0,1,2 task1_authors:0 task1_spot:0 task2_static_q_spot:0 task2_dynamic_swap_q:0)
fi
for entry in "${GRID[@]}"; do
  experiment=${entry%%:*}
  IFS=, read -ra seeds <<< "${entry#*:}"
  for seed in "${seeds[@]}"; do
    run_dir=runs/grid/$experiment/seed$seed
    if [ -f "$run_dir/metrics.json" ]; then echo "skip $run_dir (done)"; continue; fi
    rm -rf "$run_dir"
    echo "$(date +%T) start $experiment seed $seed"
    python recipes/dqn.py --config-name "$experiment" seed="$seed" run_dir="$run_dir" \
      logger.backend=csv logger.progress=false checkpoint.interval_frames=null ${OVERRIDES:-}
  done
done
