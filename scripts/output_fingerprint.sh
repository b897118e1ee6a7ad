#!/usr/bin/env bash
# Runs a fixed set of commands, covering every command of the CLI and every verify engine, and
# writes what each one wrote (stdout, JSON, CSV, run folders) into OUT, so that two builds can be
# compared byte for byte after a change that must not change any output:
#   bash scripts/output_fingerprint.sh OLD_BUILD/bpql /tmp/old
#   bash scripts/output_fingerprint.sh build/bpql /tmp/new
#   diff -r /tmp/old /tmp/new
# What differs by design between two runs is left out: run_info.json (the commit, the host),
# stderr, and the times: the documents' "seconds", "seconds_*", "wall_time_s" and "steps_per_second"
# keys, episodes.csv's wall_time_s column and the times in the reports are blanked. The petsc
# engine runs when mpiexec is found.
set -euo pipefail
bin=$(realpath "$1")
out=$2
rm -rf "$out"
mkdir -p "$out"
cd "$out"
run() {  # run NAME ARGS...: stdout to NAME.out (the exit status recorded in it too)
  local name=$1
  shift
  local status=0
  "$bin" "$@" >"$name.out" 2>/dev/null || status=$?
  echo "exit $status" >>"$name.out"
}
# verify: every engine, weights, aux-delay, the other outputs.
run verify-default verify --json verify-default.json
run verify-explicit verify --garnet 12,3,3 --seed 7 --delay 2 --engine explicit --json verify-explicit.json \
  --write-mdp garnet.mdp.json --write-policy garnet.policy.json
run verify-matrix-free verify --garnet 12,3,3 --seed 7 --delay 2 --engine matrix-free --threads 1 \
  --json verify-matrix-free.json
run verify-matrix-free-2 verify --garnet 12,3,3 --seed 7 --delay 3 --engine matrix-free --threads 2 \
  --weights uniform --alpha 0.5 --json verify-matrix-free-2.json
run verify-aux verify --toy ring --delay 3 --aux-delay 1 --json verify-aux.json
run verify-direct verify --toy gridworld --delay 1 --method direct --policy uniform --json verify-direct.json
run verify-file verify --mdp garnet.mdp.json --policy garnet.policy.json --delay 2 --json verify-file.json
mkdir -p madupite
run verify-madupite verify --toy two-state --delay 2 --export-madupite madupite --quiet
run verify-bad verify --delay -1
help=$("$bin" verify --help 2>/dev/null || true)
if command -v mpiexec >/dev/null && [[ $help == *petsc-out* ]]; then
  mkdir -p petsc-out
  read -r -a mpi_flags <<<"${BPQL_MPIEXEC_FLAGS:---oversubscribe --allow-run-as-root}"
  status=0
  OMPI_MCA_btl=${OMPI_MCA_btl:-^tcp} timeout 300 mpiexec "${mpi_flags[@]}" -n 2 "$bin" verify --garnet 12,3,3 --seed 7 \
    --delay 2 --engine petsc --json verify-petsc.json --petsc-out petsc-out --quiet >/dev/null 2>&1 || status=$?
  echo "exit $status" >verify-petsc.out
fi
# learn and sweep.
run learn-bpql learn --toy ring --delay 2 --algo bpql --policy softmax:1:0.5 --steps 20000 --seed 3 --json learn-bpql.json
run learn-ad learn --toy ring --delay 2 --algo ad-ql --aux-delay 1 --steps 20000 --seed 3 --json learn-ad.json
run sweep sweep --toy gridworld --max-delay 2 --seeds 2 --steps 3000 --csv sweep.csv
run sweep-aux sweep --aux-table 6,2,2 --branchings 2,3 --seeds 2 --csv sweep-aux.csv
# train (each algorithm, a few hundred steps), eval, seeds, resume, plot.
for algo in bpql augmented-sac delayed-sac normal-sac sac ad-sac vdpo; do
  extra=()
  [ "$algo" = ad-sac ] && extra=(--aux-delay 1)
  delay=2
  [ "$algo" = sac ] && delay=0
  run "train-$algo" train --env pendulum --algo "$algo" --obs-delay "$delay" "${extra[@]}" --steps 600 \
    --warmup 200 --update-after 200 --eval-every 300 --eval-episodes 1 --hidden 16,16 --batch 32 \
    --seed 1 --out "run-$algo" --quiet
done
run eval eval run-bpql --episodes 2
run train-seeds train --env cartpole --algo bpql --obs-delay 1 --steps 400 --warmup 100 --update-after 100 \
  --eval-every 200 --eval-episodes 1 --hidden 16 --batch 16 --seeds 0,1 --out seeds --quiet
run resume train --resume run-bpql --steps 900 --quiet
run plot plot run-bpql seeds --out curves.svg
find . -name run_info.json -delete
find . -name '*.lock' -o -name .lock | xargs -r rm -f
python3 - <<'PY'
import json, pathlib, re
TIMED = re.compile(r"^(seconds|seconds_.*|wall_time_s|steps_per_second)$")
def scrub(x):
    if isinstance(x, dict):
        return {k: ("(time)" if TIMED.match(k) else scrub(v)) for k, v in x.items()}
    if isinstance(x, list):
        return [scrub(v) for v in x]
    return x
for path in pathlib.Path(".").rglob("*"):
    if not path.is_file():
        continue
    if path.suffix == ".json":
        try:
            doc = json.loads(path.read_text())
        except ValueError:
            continue
        path.write_text(json.dumps(scrub(doc), indent=1, sort_keys=True) + "\n")
    elif path.name == "episodes.csv":
        rows = [line.split(",") for line in path.read_text().splitlines()]
        at = rows[0].index("wall_time_s")
        path.write_text("\n".join(",".join(r[:at] + ["(time)"] + r[at + 1:]) for r in rows) + "\n")
    elif path.suffix == ".out":
        text = re.sub(r"[0-9.]+ s\b", "(time) s", path.read_text())
        path.write_text(re.sub(r"[0-9.]+ steps/s", "(rate) steps/s", text))
PY
