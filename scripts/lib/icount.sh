# Shared by the Cortex-A8 cost scripts (sourced, not run): the option parsing, the counting plugin
# and the qemu invocation that counts guest instructions between the guest's ROI markers.
# See ../shared/docs/arm.md §3 for the plugin and the markers.

target=armv7-unknown-linux-gnueabihf

# icount_options DEFAULT_FRAMES HELP_LINES "$@": sets $frames from `--frames N` (else the
# default); `-h` prints lines HELP_LINES (sed range, e.g. 2,9) of the calling script.
icount_options() {
  frames=$1; local help=$2; shift 2
  while [ $# -gt 0 ]; do
    case "$1" in
      --frames) frames=$2; shift 2;;
      -h|--help) sed -n "${help}p" "$0"; exit 0;;
      *) echo "unknown argument $1" >&2; exit 2;;
    esac
  done
}

# icount_setup DEFAULT_FRAMES HELP_LINES "$@": icount_options, then icount_plugin.
icount_setup() {
  icount_options "$@"
  icount_plugin
}

# icount_plugin: builds the counting plugin once (in $ICOUNT_DIR, default target/icount) and sets
# $plugin to its path.
icount_plugin() {
  local dir=${ICOUNT_DIR:-target/icount}
  [ -f "$dir/libicount.so" ] || bash ../shared/tools/arm-icount/build.sh "$(realpath -m "$dir")" >/dev/null
  plugin=$(realpath "$dir/libicount.so")
}

# icount_run LOG BINARY ARGS...: runs the armv7 BINARY under qemu-arm -cpu cortex-a8, one count
# per marked region written to LOG ("icount: roi N insns COUNT" lines).
icount_run() {
  local log=$1; shift
  qemu-arm -L /usr/arm-linux-gnueabihf -cpu cortex-a8 -plugin "$plugin,roi=on,verbose=on" -d plugin \
    -D "$log" "$@"
}
