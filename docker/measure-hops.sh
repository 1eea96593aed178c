#!/usr/bin/env bash
# Measures what each zenoh router between the world and its agents costs a lockstep tick: the
# scenario in containers with 0 routers (the agents on the world's network, docker-compose.yml
# alone), then with all agents behind router A (1 router), router B (2) or router C (3) of
# docker/compose.sites.yml. Rounds are interleaved (0 1 2 3, 0 1 2 3, ...), so a busy spell of
# the machine spreads over every hop count instead of landing on one.
#
#   docker/build-offline.sh              # once: the image
#   docker/measure-hops.sh               # 5 rounds of the paper scenario, into out/hops
#   SWARM_HOPS_ROUNDS=3 SWARM_HOPS_OUT=out/hops-3 docker/measure-hops.sh
#
# Writes <out>/hops.csv (one row per run, from each run's summary.json) and prints the table of
# medians that docs/containers.md shows. Each run's folder stays in <out>/h<hops>-r<round>.
#
#   SWARM_HOPS_ROUNDS  rounds (each runs every hop count once); 0 prints the table of an
#                      existing <out>/hops.csv again [5]
#   SWARM_HOPS_OUT     output folder [./out/hops]
#   SWARM_SCENARIO     scenario [./scenarios/paper.toml]
#   SWARM_UAVS         its UAV count [5]
#   SWARM_IMAGE        image [uav-swarm:local]
set -euo pipefail

repo="$(cd "$(dirname "$0")/.." && pwd)"
rounds="${SWARM_HOPS_ROUNDS:-5}"
out="${SWARM_HOPS_OUT:-$repo/out/hops}"
uavs="${SWARM_UAVS:-5}"
project="swarm-hops"

die() { echo "error: $*" >&2; exit 2; }

command -v jq >/dev/null || die "jq is missing (it reads each run's summary.json)"
docker info >/dev/null 2>&1 || die "no Docker engine answers"
if command -v docker-compose >/dev/null; then compose=(docker-compose); else compose=(docker compose); fi
docker image inspect "${SWARM_IMAGE:-uav-swarm:local}" >/dev/null 2>&1 \
    || die "no image ${SWARM_IMAGE:-uav-swarm:local}: run docker/build-offline.sh first"

mkdir -p "$out"
out="$(cd "$out" && pwd)"
export SWARM_USER="${SWARM_USER:-$(id -u):$(id -g)}"
export SWARM_SCENARIO="${SWARM_SCENARIO:-$repo/scenarios/paper.toml}"
unset SWARM_UAVS_A SWARM_UAVS_B SWARM_UAVS_C

main=(-f "$repo/docker-compose.yml")
sites=(-f "$repo/docker-compose.yml" -f "$repo/docker/compose.sites.yml")
# The compose files and scales of a run whose agents are `hops` routers away from the world.
# Routers past the agents' site are not started: they would only take CPU from the others.
setup() {
    case "$1" in
        0) files=("${main[@]}"); scales=(--scale "agent=$uavs") ;;
        1) files=("${sites[@]}"); scales=(--scale "agent=$uavs" --scale agent-b=0 --scale agent-c=0
                                          --scale router-b=0 --scale router-c=0) ;;
        2) files=("${sites[@]}"); scales=(--scale agent=0 --scale "agent-b=$uavs" --scale agent-c=0
                                          --scale router-c=0) ;;
        3) files=("${sites[@]}"); scales=(--scale agent=0 --scale agent-b=0 --scale "agent-c=$uavs") ;;
    esac
}

trap 'setup 3; "${compose[@]}" -p "$project" "${files[@]}" down -v --remove-orphans --timeout 5 >/dev/null 2>&1 || true' EXIT

csv="$out/hops.csv"
[[ "$rounds" == 0 && -f "$csv" ]] || echo "hops,round,status,tick_p50_us,tick_p99_us,wall_time_s,startup_s,ticks,sim_time_s,achieved_speed,up_s" >"$csv"
for round in $(seq 1 "$rounds"); do
    for hops in 0 1 2 3; do
        setup "$hops"
        dir="$out/h$hops-r$round"
        rm -rf "$dir" && mkdir -p "$dir"
        start=$(date +%s.%N)
        SWARM_OUT="$dir" SWARM_RUN="hops-$hops-$round" "${compose[@]}" -p "$project" "${files[@]}" \
            up --no-color --exit-code-from world "${scales[@]}" world >"$dir/compose-up.log" 2>&1 || true
        end=$(date +%s.%N)
        "${compose[@]}" -p "$project" "${files[@]}" down -v --remove-orphans --timeout 5 >/dev/null 2>&1
        [[ -f "$dir/summary.json" ]] || die "no summary.json from the run with $hops routers: see $dir/compose-up.log"
        jq -r --arg h "$hops" --arg r "$round" --arg up "$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.2f", b - a }')" \
            '[$h, $r, .status, .tick_rtt_us.p50, .tick_rtt_us.p99, .wall_time_s, .startup_s, .ticks, .sim_time_s,
              .achieved_speed, $up] | @csv' "$dir/summary.json" | tr -d '"' >>"$csv"
        tail -n 1 "$csv"
    done
done

# Medians per hop count, with the range of p50 over the rounds; the increment is the median
# p50's step from one router fewer.
echo
echo "| routers | tick p50 [µs] median (range) | tick p99 [µs] | wall per tick [µs] | sim/wall | start-up [s] | + per router, p50 [µs] |"
echo "|---:|---:|---:|---:|---:|---:|---:|"
median() { sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
column() { awk -F, -v h="$1" -v c="$2" 'NR > 1 && $1 == h { print $c }' "$csv"; }
previous=""
fit=""
for hops in 0 1 2 3; do
    p50=$(column "$hops" 4 | median)
    lo=$(column "$hops" 4 | sort -g | head -n 1)
    hi=$(column "$hops" 4 | sort -g | tail -n 1)
    p99=$(column "$hops" 5 | median)
    per_tick=$(awk -F, -v h="$hops" 'NR > 1 && $1 == h { print $6 / $8 * 1e6 }' "$csv" | median)
    speed=$(column "$hops" 10 | median)
    startup=$(column "$hops" 7 | median)
    step=$([[ -n "$previous" ]] && awk -v a="$p50" -v b="$previous" 'BEGIN { printf "%+.0f", a - b }' || echo "")
    awk -v h="$hops" -v p50="$p50" -v lo="$lo" -v hi="$hi" -v p99="$p99" -v t="$per_tick" -v s="$speed" \
        -v st="$startup" -v step="$step" \
        'BEGIN { printf "| %d | %.0f (%.0f–%.0f) | %.0f | %.0f | %.1f× | %.2f | %s |\n", h, p50, lo, hi, p99, t, s, st, step }'
    previous="$p50"
    fit+="$hops $p50 $per_tick"$'\n'
done
# rtt ≈ base + routers × per router: a least-squares line through the four medians; and what a
# tick costs beyond its round trip (the world's own work), from the same medians.
awk 'NF { n++; sx += $1; sy += $2; sxx += $1 * $1; sxy += $1 * $2; over += $3 - $2 }
     END { slope = (n * sxy - sx * sy) / (n * sxx - sx * sx); base = (sy - slope * sx) / n
           printf "\nfit: tick p50 ≈ %.0f µs + routers × %.0f µs; wall per tick ≈ p50 + %.0f µs\n", base, slope, over / n }' \
    <<<"$fit"
echo
echo "rows: $csv"
