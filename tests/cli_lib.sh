# Helpers shared by the CLI shell tests (sourced).
fail() { echo "FAIL: $*"; exit 1; }

# expect_error WHAT WANT OUT CMD...: CMD exits non-zero with exactly one
# non-log line on stderr containing WANT, and leaves no OUT behind.
expect_error() {
  local what=$1 want=$2 out=$3
  shift 3
  local err rc
  err=$("$@" 2>&1 >/dev/null | grep -v '^\[')
  rc=${PIPESTATUS[0]}
  "$@" >/dev/null 2>&1 && fail "$what: exit 0"
  [ "$(printf '%s\n' "$err" | grep -c .)" -eq 1 ] || fail "$what: expected one error line, got: $err"
  case "$err" in *"$want"*) ;; *) fail "$what: '$err' lacks '$want'" ;; esac
  [ -n "$out" ] && [ -e "$out" ] && fail "$what: left $out"
  echo "ok: $what -> $err"
}

# fast_datagen_config FILE [EVERY]: a quick datagen config (128 px, the mesh's
# own points and face box, a new identity every EVERY samples, default 50).
fast_datagen_config() {
  cat > "$1" <<YAML
image_size: 128
landmarks: projected
face_box: projected
identity: {sigma: 1.0, every: ${2:-50}}
expression: {reasonable: $configs/reasonable.yaml}
YAML
}
