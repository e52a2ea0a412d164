#!/usr/bin/env bash
# Regenerates every golden on purpose (after a deliberate change of the numerics or of a shipped scene), then shows
# what changed. Run from the repository root after building into build/:  bash tests/golden/regenerate.sh
set -euo pipefail
export ORGANBEM_UPDATE_GOLDENS=1
./build/tests/organbem_io_tests --gtest_filter='Golden*'                       # static scenes' solutions
./build/tests/organbem_core_tests --gtest_filter='Hertz.Shipped*'              # scenes/meshes/hertz_block.obj
./build/tests/organbem_bullet_tests --gtest_filter='Palpation*:PullPush*:Compressibility*:HertzScene*:KidneyDrag*:Organs.KidneyAndMass*'  # run traces
git status --short tests/golden scenes/meshes
