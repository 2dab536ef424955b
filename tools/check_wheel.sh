#!/usr/bin/env bash
# carbot as a user gets it: build the wheel, install it into a fresh venv with the fleet's
# constraints (constraints/fleet.txt), and from an empty directory outside the source tree run
# the dry run, a simulation and a swarm of shipped formations, config init + config check, a trials
# table (and --scheduler without the cluster extra), and config check of a telemetry config before
# and after the telemetry extra is installed.
#
#   tools/check_wheel.sh            # uses python3; PYTHON=python3.13 tools/check_wheel.sh for another
#
# .ci/run calls it. Everything happens in a temporary directory, removed at the end
# (KEEP=1 keeps it and prints where).
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
python=${PYTHON:-python3}
work=$(mktemp -d "${TMPDIR:-/tmp}/carbot-wheel.XXXXXX")
if [ "${KEEP:-}" = 1 ]; then trap 'echo "kept $work"' EXIT; else trap 'rm -rf "$work"' EXIT; fi

say() { printf 'check_wheel: %s\n' "$*"; }
fail() { say "FAILED: $*"; exit 1; }

# Build from a copy: setuptools leaves build/ and *.egg-info in the tree it builds in.
mkdir "$work/src" "$work/dist" "$work/empty"
cp -R "$repo/pyproject.toml" "$repo/README.md" "$repo/carbot" "$work/src/"
find "$work/src" -name __pycache__ -prune -exec rm -rf {} +
"$python" -m venv "$work/venv"
pip=("$work/venv/bin/python" -m pip -q --disable-pip-version-check)
"${pip[@]}" wheel --no-deps -w "$work/dist" "$work/src" 2>&1 | grep -v '^WARNING: Location' || true
wheels=("$work/dist"/carbot-*.whl)
[ -f "${wheels[0]}" ] || fail "no wheel built"
wheel=${wheels[0]}
say "built $(basename "$wheel")"

# First without the telemetry extra: the car's runtime dependencies only.
"${pip[@]}" install -c "$repo/constraints/fleet.txt" "$wheel" 2>&1 | grep -v '^WARNING: Location' || true
export PATH="$work/venv/bin:$PATH"
unset CARBOT_CONFIG PYTHONPATH
cd "$work/empty"
where=$(python -c 'import carbot; print(carbot.__file__)')
case "$where" in "$work/venv/"*) ;; *) fail "carbot imported from $where, not the fresh venv" ;; esac

run() {  # run CMD...: must exit 0; prints the line that says "converged", else its last line
    local out line
    out=$("$@" 2>&1) || { printf '%s\n' "$out" | tail -n 20; fail "$*"; }
    line=$(printf '%s\n' "$out" | grep -m 1 -E '"converged"|^converged' || printf '%s\n' "$out" | tail -n 1)
    say "ok: $* -> $(printf '%s' "$line" | sed 's/^ *//' | cut -c 1-150)"
}

run carbot run --dry-run --fast
run carbot sim --formation t5 --json
run carbot sim wedge --iterations 300
run carbot config init cfg
run carbot config check cfg/carbot.yaml
run timeout 60 carbot swarm --formation square4 --cars 4 --max-steps 60

# a wrong name lists the shipped ones (read from the installed package)
set +e
out=$(carbot sim --formation pentagram 2>&1)
code=$?
set -e
case "$code:$out" in 2:*"known names: diamond4, line4, square4"*) ;; *) printf '%s\n' "$out"; fail "a wrong name: exit $code" ;; esac
say "ok: carbot sim --formation pentagram -> exit 2: $out"

# telemetry on, zenoh not installed: one line, the fix named, exit 2
printf 'telemetry:\n  enabled: true\n' > telemetry-on.yaml
set +e
out=$(carbot config check telemetry-on.yaml 2>&1)
code=$?
set -e
[ "$code" = 2 ] || { printf '%s\n' "$out"; fail "config check without zenoh exited $code, not 2"; }
case "$out" in *"pip install 'carbot[telemetry]'"*) ;; *) printf '%s\n' "$out"; fail "the fix is not named" ;; esac
[ "$(printf '%s\n' "$out" | wc -l)" = 1 ] || { printf '%s\n' "$out"; fail "more than one line"; }
say "ok: without zenoh, carbot config check telemetry-on.yaml -> exit 2: $out"

# a table on a cluster, dask not installed: one line, the extra named, exit 2, before any trial runs
set +e
out=$(carbot sim --trials 1 --formations square4 --json-out trials.jsonl --scheduler tcp://127.0.0.1:8786 2>&1)
code=$?
set -e
[ "$code" = 2 ] && [ "$(printf '%s\n' "$out" | wc -l)" = 1 ] && [ ! -e trials.jsonl ] \
    || { printf '%s\n' "$out"; fail "--scheduler without dask: exit $code"; }
case "$out" in *"pip install 'carbot[cluster]'"*) ;; *) printf '%s\n' "$out"; fail "the cluster extra is not named" ;; esac
say "ok: without dask, carbot sim --trials 1 --scheduler ... -> exit 2: $out"
run carbot sim --trials 2 --formations square4 --dynamics-list single --iterations 60 --json-out trials.jsonl
[ "$(wc -l < trials.jsonl)" = 5 ] || fail "trials.jsonl: not a header and 4 trials"

"${pip[@]}" install -c "$repo/constraints/fleet.txt" "$wheel[telemetry]" 2>&1 | grep -v '^WARNING: Location' || true
run carbot config check telemetry-on.yaml
"${pip[@]}" check >/dev/null || fail "pip check"
pins=$(grep -E '^[A-Za-z]' "$repo/constraints/fleet.txt")
off=$(python -m pip freeze | grep -vixF -f - <(printf '%s\n' "$pins") || true)
[ -z "$off" ] || fail "not at the fleet's versions: $off"
say "passed: the $(printf '%s\n' "$pins" | wc -l) runtime packages at constraints/fleet.txt's versions"
