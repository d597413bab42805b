#!/usr/bin/env bash
# Every numeric flag of every fxr subcommand, walked from --help: each says
# its range in words, and a value outside it (and one that is not a number)
# gets one line naming the flag, the range and the value, and exit 1.
# Usage: cli_bad_flags.sh FXR [CHARACTER (unused)]
set -u
fxr=$1
failures=0 checked=0

subcommands() {  # the names listed under "Subcommands:" in `fxr $* --help`
  "$fxr" "$@" --help | awk '/^Subcommands:/{on=1; next} on && /^  [a-z]/{print $1}'
}

# expect_refused "CMD..." FLAG VALUE WORDS
expect_refused() {
  local cmd=$1 flag=$2 value=$3 words=$4 err rc lines
  # shellcheck disable=SC2086  # cmd is words
  err=$("$fxr" $cmd "$flag=$value" 2>&1 >/dev/null)
  rc=$?
  lines=$(printf '%s\n' "$err" | grep -c .)
  checked=$((checked + 1))
  if [ "$rc" -ne 1 ] || [ "$lines" -ne 1 ] || [[ "$err" != *"$flag: $words, got $value"* ]]; then
    echo "FAIL: fxr $cmd $flag=$value: exit $rc, $lines line(s): $err"
    failures=$((failures + 1))
  fi
}

num='-?[0-9]+(\.[0-9]+)?(e[-+]?[0-9]+)?'  # how flags.cpp writes a limit (%g)

check_command() {
  local cmd=$1 line flag type words lo hi
  while IFS= read -r line; do
    flag=$(sed -E 's/^ +(-[a-z],)?(--[a-z0-9-]+) .*/\2/' <<<"$line")
    type=$(sed -E 's/^ +(-[a-z],)?--[a-z0-9-]+ ([A-Z]+).*/\2/' <<<"$line")
    words=$(grep -oE "^ +(-[a-z],)?--[a-z0-9-]+ [A-Z]+:a (whole number (>= $num|in \[$num, $num\])|number (>=? $num|in [[(]$num, $num\]))" \
              <<<"$line" | sed -E 's/^[^:]*://')
    if [ -z "$words" ]; then
      echo "FAIL: fxr $cmd $flag ($type) does not say its range: $line"
      failures=$((failures + 1))
      continue
    fi
    expect_refused "$cmd" "$flag" x "$words"
    case "$words" in
      "a whole number >= "*)
        lo=${words#a whole number >= }
        expect_refused "$cmd" "$flag" $((lo - 1)) "$words" ;;
      "a whole number in ["*)
        lo=${words#a whole number in [}; hi=${lo#*, }; hi=${hi%]}; lo=${lo%%,*}
        expect_refused "$cmd" "$flag" $((lo - 1)) "$words"
        expect_refused "$cmd" "$flag" $((hi + 1)) "$words" ;;
      "a number > "*)
        expect_refused "$cmd" "$flag" "${words#a number > }" "$words" ;;
      "a number >= "*)
        expect_refused "$cmd" "$flag" "$(awk -v v="${words#a number >= }" 'BEGIN{print v - 1}')" "$words" ;;
      "a number in "*)
        lo=${words#a number in ?}; hi=${lo#*, }; hi=${hi%?}; lo=${lo%%,*}
        expect_refused "$cmd" "$flag" "$(awk -v v="$lo" 'BEGIN{print v - 1}')" "$words"
        expect_refused "$cmd" "$flag" "$(awk -v v="$hi" 'BEGIN{print v + 1}')" "$words" ;;
      *) echo "FAIL: fxr $cmd $flag: unknown range words '$words'"; failures=$((failures + 1)) ;;
    esac
  done < <("$fxr" $cmd --help | grep -E '^ +(-[a-z],)?--[a-z0-9-]+ (INT|UINT|FLOAT|NUMBER)')
}

commands=()
for top in $(subcommands); do
  commands+=("$top")
  for inner in $(subcommands "$top"); do commands+=("$top $inner"); done
done
[ "${#commands[@]}" -ge 15 ] || { echo "FAIL: only ${#commands[@]} subcommands found in --help"; exit 1; }
for cmd in "${commands[@]}"; do check_command "$cmd"; done
[ "$checked" -ge 50 ] || { echo "FAIL: only $checked bad values tried (the help walk broke?)"; failures=$((failures + 1)); }
echo "$checked bad values over ${#commands[@]} subcommands, $failures failures"
[ "$failures" -eq 0 ]
