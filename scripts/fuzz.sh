#!/usr/bin/env bash
# Fuzzing fxr's loaders with libFuzzer (see docs/reliability.md, "Fuzzing").
#   scripts/fuzz.sh build                 configure and build build-fuzz (clang, ASan, UBSan, libFuzzer)
#   scripts/fuzz.sh seeds                 seed corpora from the test data into build-fuzz/fuzz/seeds/
#   scripts/fuzz.sh run TARGET MINUTES    fuzz TARGET; its corpus grows in build-fuzz/fuzz/corpus/TARGET,
#                                         what fails lands in build-fuzz/fuzz/findings/TARGET
#   scripts/fuzz.sh keep TARGET           minimise the corpus into tests/fuzz/corpus/TARGET (what CI replays)
# TARGET is a name of tests/fuzz/CMakeLists.txt's list (character, dataset, ...).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
b=build-fuzz
fz=$b/fuzz
cmd=${1:-}

build() {
  # Debian's clang carries libFuzzer and the sanitizer runtimes (not needed by CI).
  command -v clang++ >/dev/null || apt-get install -y -q clang >/dev/null
  if [ ! -f $b/build.ninja ]; then
    cmake -S . -B $b -G Ninja -DCMAKE_BUILD_TYPE=Release -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
      -DFXR_SANITIZE=address,undefined -DFXR_FUZZ=ON >/dev/null
  fi
  cmake --build $b -j "$(nproc)"
}

seeds() {
  local s=$fz/seeds w=$fz/work fxr=${FXR:-build/cli/fxr} ict=${FXR_ICT:-../shared/assets/ict-facekit.tar.xz}
  [ -x $fxr ] || { echo "fuzz.sh: build fxr first (scripts/build.sh)" >&2; exit 1; }
  rm -rf $s $w && mkdir -p $w
  for f in tests/fuzz/fuzz_*.cpp; do t=${f#tests/fuzz/fuzz_}; mkdir -p $s/${t%.cpp}; done
  # Configs: the shipped ones.
  cp configs/datagen*.yaml $s/datagen_config/; cp configs/render.yaml $s/render_config/
  cp configs/train*.yaml $s/train_config/; cp configs/regions.yaml $s/regions/; cp configs/reasonable.yaml $s/reasonable/
  # A tiny character, and ICT's own files cut short (the whole model is 100 MB).
  $b/tests/fuzz/seed_character $s/character
  mkdir -p $w/ict/FaceXModel
  tar -xJf "$ict" -C $w/ict --wildcards '*/FaceXModel/generic_neutral_mesh.obj' '*/FaceXModel/vertex_indices.json' \
    '*/README.md'
  local obj; obj=$(find $w/ict -name generic_neutral_mesh.obj | head -1)
  { awk '/^v /{print; if (++n == 40) exit}' "$obj"; awk '/^f /{print; if (++n == 20) exit}' "$obj"; } > $s/ict_obj/neutral.obj
  cp $s/ict_obj/neutral.obj $w/ict/FaceXModel/generic_neutral_mesh.obj
  cp "$(find $w/ict -name vertex_indices.json | head -1)" $w/ict/FaceXModel/
  cp "$(find $w/ict -maxdepth 2 -name README.md | head -1)" $w/ict/README.md
  tar -cJf $s/ict_archive/cut.tar.xz -C $w/ict FaceXModel README.md
  cp "$(dirname "$ict")/ict-sample_identity_coeffs.json" $s/identity_json/ 2>/dev/null || true
  printf '{"identity_coefficients": [%s]}\n' "$(seq -s, 0.01 0.01 1.0)" > $s/identity_json/ramp.json
  printf 'yaw,pitch,roll\n10.5,-3,0.25\n-20,5,1e-2\n' > $s/pose_bank/poses.csv
  # A small dataset, conventions fitted on it, and the run kept in tests/fuzz/run.
  printf 'image_size: 128\nlandmarks: projected\nface_box: projected\n' > $w/fast.yaml
  $fxr datagen --config $w/fast.yaml --count 6 --seed 1 -o $s/dataset/small.h5 2>/dev/null
  $fxr datagen --count 200 --seed 2 -o $w/detected.h5 2>/dev/null
  $fxr conventions fit --data $w/detected.h5 --shape-modes 0 --pose-degree 1 -o $s/conventions/conv.json >/dev/null 2>&1
  cp tests/fuzz/run/model.json $s/run_model_json/; cp tests/fuzz/run/best.pt $s/checkpoint/
  du -sh $s/*
}

case "$cmd" in
  build) build ;;
  seeds) seeds ;;
  run)
    t=$2 minutes=$3
    mkdir -p $fz/corpus/$t $fz/findings/$t
    start=$(date +%s)
    # -timeout: an input slower than 10 s is a hang; -rss_limit_mb: runaway memory.
    # The tests' leak suppressions: what libtorch and libhdf5 lose on their own
    # error paths is theirs (tests/fuzz/known/README.md).
    (cd $fz/findings/$t && LSAN_OPTIONS=suppressions=$root/tests/sanitizers/lsan.supp:print_suppressions=0 \
      "$root/$b/tests/fuzz/fuzz_$t" -max_total_time=$((minutes * 60)) -timeout=10 \
      -rss_limit_mb=4096 -print_final_stats=1 ${FUZZ_ARGS:-} \
      "$root/$fz/corpus/$t" "$root/$fz/seeds/$t" $( [ -d "$root/tests/fuzz/corpus/$t" ] && echo "$root/tests/fuzz/corpus/$t" ))
    echo "fuzz.sh: $t ran $(( ($(date +%s) - start) / 60 )) min"
    ;;
  keep)
    # The seeds, and what the corpus found up to 64 KB an input (the repository
    # keeps kilobytes, not the conventions target's 400 KB mutants).
    t=$2
    rm -rf tests/fuzz/corpus/$t.new $fz/small/$t && mkdir -p tests/fuzz/corpus/$t.new $fz/small/$t
    find $fz/corpus/$t -type f -size -65k -exec cp {} $fz/small/$t/ \;
    $b/tests/fuzz/fuzz_$t -merge=1 -timeout=10 tests/fuzz/corpus/$t.new $fz/seeds/$t $fz/small/$t \
      $( [ -d tests/fuzz/corpus/$t ] && echo tests/fuzz/corpus/$t ) 2>&1 | tail -1
    rm -rf tests/fuzz/corpus/$t && mv tests/fuzz/corpus/$t.new tests/fuzz/corpus/$t
    ;;
  *) sed -n '2,8p' "$0" >&2; exit 2 ;;
esac
