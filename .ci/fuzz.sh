#!/usr/bin/env bash
# Runs every libFuzzer target of a -DORGANBEM_FUZZ=ON build for a bounded time, two at a time (one per core).
#   .ci/fuzz.sh BUILD_DIR SECONDS [TARGET...]      e.g. .ci/fuzz.sh build-fuzz 60 scene mesh_ply
# Seed corpus (made fresh every run, kept in BUILD_DIR/fuzz/corpus/TARGET with what the fuzzer adds): the shipped
# scenes, small `organbem mesh KIND --out` meshes in each format, tests/fuzz/seeds/TARGET (hand-made glTF/GLB,
# ASCII STL, PLY variants, an OBJ with quads and groups), a valid cache of the target's spec, and every
# tests/fuzz/regressions/TARGET input. A crash, leak, timeout (-timeout=10 s per input) or out-of-memory
# (-rss_limit_mb=2048) fails the script; the input is left in BUILD_DIR/fuzz/artifacts/TARGET/. To keep it as a
# regression test: copy it to tests/fuzz/regressions/TARGET/ (ctest fuzz_regressions.TARGET replays it).
# ORGANBEM_CLI: the organbem binary used for the mesh seeds (default build/organbem, else BUILD_DIR/organbem).
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
root=$PWD
b=${1:?usage: .ci/fuzz.sh BUILD_DIR SECONDS [TARGET...]}
secs=${2:?usage: .ci/fuzz.sh BUILD_DIR SECONDS [TARGET...]}
shift 2
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(scene mesh_obj mesh_stl mesh_ply mesh_off mesh_gltf mesh_glb cache cache_payload)
b=$(cd "$b" && pwd)
fz=$b/tests/fuzz
cli=${ORGANBEM_CLI:-}
if [ -z "$cli" ]; then
  if [ -x build/organbem ]; then cli=$root/build/organbem; else cli=$b/organbem; fi
fi
. "$root/.ci/sanitizer_env.sh"

seed() {  # seed TARGET DIR
  local t=$1 d=$2
  case $t in
    scene) cp scenes/*.yaml "$d/" ;;
    mesh_obj|mesh_stl|mesh_ply|mesh_off)
      local ext=${t#mesh_}
      "$cli" mesh box --divisions 1,1,1 --out "$d/box1.$ext" >/dev/null
      "$cli" mesh box --divisions 2,2,1 --grade_toward 0,0,0 --grading 2 --out "$d/box2.$ext" >/dev/null
      "$cli" mesh icosphere --frequency 1 --out "$d/ico1.$ext" >/dev/null
      "$cli" mesh shell --frequency 1 --out "$d/shell1.$ext" >/dev/null
      "$cli" mesh capsule --segments 5 --rings 1 --out "$d/capsule.$ext" >/dev/null ;;
    cache|cache_payload)
      ORGANBEM_FUZZ_WRITE_SEED=$d/valid.seed "$fz/organbem_fuzz_$t" -runs=0 "$b/fuzz/empty" >/dev/null 2>&1 ;;
  esac
  cp tests/fuzz/seeds/"$t"/* "$d/" 2>/dev/null
  cp tests/fuzz/regressions/"$t"/* "$d/" 2>/dev/null
  return 0
}

dict_of() {
  case $1 in
    scene) echo tests/fuzz/scene.dict ;;
    mesh_gltf|mesh_glb) echo tests/fuzz/gltf.dict ;;
    mesh_*) echo "tests/fuzz/${1#mesh_}.dict" ;;
  esac
}

run_one() {  # run_one TARGET -> exit status of the fuzzer
  local t=$1 d=$b/fuzz/corpus/$1 a=$b/fuzz/artifacts/$1 log=$b/fuzz/$1.log dict
  rm -rf "$a"
  mkdir -p "$d" "$a"
  seed "$t" "$d"
  dict=$(dict_of "$t")
  "$fz/organbem_fuzz_$t" -max_total_time="$secs" -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 \
    -artifact_prefix="$a/" ${dict:+-dict="$dict"} "$d" >"$log" 2>&1
}

mkdir -p "$b/fuzz/empty"
for t in "${targets[@]}"; do
  [ -x "$fz/organbem_fuzz_$t" ] || { echo "fuzz.sh: $fz/organbem_fuzz_$t not built (cmake --build $b --target organbem_fuzz_all)" >&2; exit 2; }
done

declare -A pid_of
status=0
running=0
report() {  # report TARGET RC
  local t=$1 rc=$2 log=$b/fuzz/$1.log
  local execs cov
  execs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$log" | awk '{print $2}')
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | awk '{print $2}')
  if [ "$rc" -eq 0 ]; then
    echo "fuzz $t: ok, ${execs:-?} inputs in ${secs} s, coverage ${cov:-?} edges, corpus $(ls "$b/fuzz/corpus/$t" | wc -l)"
  else
    echo "fuzz $t: FAILED (exit $rc); log $log, input(s): $(ls "$b/fuzz/artifacts/$t" 2>/dev/null | tr '\n' ' ')"
    grep -E '^(==[0-9]+==ERROR|SUMMARY|.*runtime error)|#[0-9]+ 0x' "$log" | head -25
    status=1
  fi
}
for t in "${targets[@]}"; do
  if [ "$running" -ge 2 ]; then
    wait -n -p done_pid; rc=$?
    report "${pid_of[$done_pid]}" "$rc"; running=$((running - 1))
  fi
  run_one "$t" & pid_of[$!]=$t; running=$((running + 1))
done
while [ "$running" -gt 0 ]; do
  wait -n -p done_pid; rc=$?
  report "${pid_of[$done_pid]}" "$rc"; running=$((running - 1))
done
exit $status
