# Sourced by gpu_alloc.sh and gpu_gain.sh after the preamble (needs its `ev`): one evaluate process that runs the
# chunk-2 PGF-MAPPO + line_of_sight policy with its defaults first (row los_c2), then once per NAME:KEY=VALUE
# setting, each a row NAME over the same starts, on the 1000 dev episodes of 20x20 of dev seed SEED.
#   settings_row OUT SEED NAME:KEY=VALUE...
settings_row() {
  local out=$1 seed=$2 p=checkpoints/chunk2/los/pgf_mappo; shift 2
  local methods="los_c2" args="--policy los_c2=$p"
  for s in "$@"; do
    local name=${s%%:*} kv=${s#*:}
    methods="$methods $name"; args="$args --policy $name=$p --switch $name:$kv"
  done
  ev $out los_c2 --methods $methods $args --sizes 20 --layout-set dev --episodes 1000 --seed $seed
}
