#!/bin/bash
export CCFG_HOME=/tmp/ccfg-home-models
for round in 1 2 3; do
  (cd /tmp/base && .venv/bin/ccfg bench load --seconds 20 --json --out /tmp/loadab/b3_before_$round.json > /dev/null 2>&1)
  (cd /work/main && .venv/bin/ccfg bench load --seconds 20 --json --out /tmp/loadab/b3_after_$round.json > /dev/null 2>&1)
done
echo done > /tmp/loadab/b3.done
