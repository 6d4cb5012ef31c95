#!/usr/bin/env bash
# robomach installer (Linux: needs GNU find, bash, cargo, Python >= 3.9). Windows: installer/install.ps1,
# the same options. (macOS would need GNU find for the install snapshot.)
set -euo pipefail

usage() {
    cat <<'EOF'
Usage: installer/install.sh (--prefix DIR | --venv DIR) [options]
       installer/install.sh (--prefix DIR | --venv DIR) [--manifest FILE] --uninstall

Builds the robomach CLI and the Python wheel (robomach, module robomach._native) from this
source tree and installs them:

  --prefix DIR         the CLI into DIR/bin/robomach, the wheel with `pip install --prefix DIR`
                       (DIR/lib/pythonX.Y/site-packages: put it on PYTHONPATH).
  --venv DIR           the wheel pip-installed into the virtual environment DIR (made with
                       `PYTHON -m venv` if it does not exist), the CLI into DIR/bin/robomach.
  --robodk-posts DIR   also copy the RoboDK adapter (Robomach_Optimizing.py, a post that wraps a
                       vendor post of that folder) into RoboDK's Posts folder DIR.
  --sprutcam DIR       also copy the SprutCAM X hook (installer/sprutcam/RobomachPostRunner.cs and
                       its README.md) into DIR, the folder of your SprutCAM post.
  --profile NAME       cargo profile of both builds: release (default) or dev (faster to build).
  --python PY          the interpreter for the venv, pip and the wheel (default: python3).
  --manifest FILE      where the manifest is written/read (default: DIR/share/robomach/
                       install-manifest.txt of the prefix or venv).
  --uninstall          remove exactly what the manifest lists: files whose content is still what
                       was installed, then the directories the install created if they are empty.
                       Files added or changed since are kept (and reported).
  -h, --help           this text.

Environment: CARGO_TARGET_DIR (build directory, default ./target), CARGO, MATURIN (default: a
maturin on PATH, else one pip-installed into CARGO_TARGET_DIR/installer-venv).

The manifest lists every file and directory the install created, with the files' SHA-256.
Installing again with the same build and options changes nothing; a different build or options
first uninstalls the old manifest's files, so nothing is installed twice. An existing file of the
same name as an adapter is never overwritten (the install stops).
EOF
}

die() { echo "install.sh: error: $*" >&2; exit 1; }
note() { echo "install.sh: $*"; }

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# The SprutCAM X hook (see installer/sprutcam/README.md): what --sprutcam copies.
SPRUTCAM_FILES=("$ROOT/installer/sprutcam/RobomachPostRunner.cs" "$ROOT/installer/sprutcam/README.md")
PREFIX="" VENV="" POSTS="" SPRUTCAM="" PROFILE="release" PYTHON="${PYTHON:-python3}" MANIFEST="" UNINSTALL=0

abspath() { # absolute path of a file or directory that may not exist yet
    local p="$1"
    case "$p" in /*) ;; *) p="$PWD/$p" ;; esac
    # normalise /./ and trailing slashes (no symlink resolution: the user's path is kept)
    p="$(printf '%s' "$p" | sed -e 's#/\./#/#g' -e 's#/\.$##' -e 's#//*#/#g' -e 's#\(.\)/$#\1#')"
    printf '%s' "$p"
}

while [ $# -gt 0 ]; do
    case "$1" in
        --prefix) [ $# -ge 2 ] || die "--prefix needs a directory"; PREFIX="$(abspath "$2")"; shift 2 ;;
        --venv) [ $# -ge 2 ] || die "--venv needs a directory"; VENV="$(abspath "$2")"; shift 2 ;;
        --robodk-posts) [ $# -ge 2 ] || die "--robodk-posts needs a directory"; POSTS="$(abspath "$2")"; shift 2 ;;
        --sprutcam) [ $# -ge 2 ] || die "--sprutcam needs a directory"; SPRUTCAM="$(abspath "$2")"; shift 2 ;;
        --profile) [ $# -ge 2 ] || die "--profile needs a name"; PROFILE="$2"; shift 2 ;;
        --python) [ $# -ge 2 ] || die "--python needs an interpreter"; PYTHON="$2"; shift 2 ;;
        --manifest) [ $# -ge 2 ] || die "--manifest needs a file"; MANIFEST="$(abspath "$2")"; shift 2 ;;
        --uninstall) UNINSTALL=1; shift ;;
        -h | --help) usage; exit 0 ;;
        *) die "unknown option '$1' (see --help)" ;;
    esac
done

if [ -n "$PREFIX" ] && [ -n "$VENV" ]; then die "give --prefix or --venv, not both"; fi
if [ -z "$PREFIX" ] && [ -z "$VENV" ]; then die "give --prefix DIR or --venv DIR (see --help)"; fi
DEST="${PREFIX:-$VENV}"
[ -n "$MANIFEST" ] || MANIFEST="$DEST/share/robomach/install-manifest.txt"
case "$PROFILE" in
    release) PROFILE_DIR=release ;;
    dev) PROFILE_DIR=debug ;;
    *) die "--profile must be release or dev, got '$PROFILE'" ;;
esac

sha() { # sha256 of a file
    if command -v sha256sum >/dev/null 2>&1; then sha256sum "$1" | cut -d' ' -f1; else shasum -a 256 "$1" | cut -d' ' -f1; fi
}

# ---- uninstall --------------------------------------------------------------------------------

uninstall_manifest() { # remove what manifest $1 lists, keeping what changed since
    local m="$1" kind hash path copy
    [ -f "$m" ] || die "no manifest at $m: nothing was installed there (or give --manifest)"
    head -n 1 "$m" | grep -q '^# robomach install manifest' || die "$m is not a robomach install manifest"
    copy="$(mktemp)"
    cp -- "$m" "$copy"
    while IFS=' ' read -r kind hash path; do
        [ "$kind" = "file" ] || continue
        if [ -L "$path" ]; then
            rm -f -- "$path"
        elif [ -f "$path" ]; then
            if [ "$(sha "$path")" = "$hash" ]; then rm -f -- "$path"; else note "kept $path (changed since it was installed)"; fi
        fi
    done <"$copy"
    rm -f -- "$m"
    # the directories the install created, deepest first, if nothing else is in them
    awk '$1 == "dir" { sub(/^dir - /, ""); print length($0) "\t" $0 }' "$copy" | sort -rn | cut -f2- |
        while IFS= read -r path; do
            if [ -d "$path" ]; then rmdir -- "$path" 2>/dev/null || note "kept $path (not empty)"; fi
        done
    rm -f -- "$copy"
}

do_uninstall() {
    uninstall_manifest "$1"
    note "uninstalled what $1 listed"
}

if [ "$UNINSTALL" -eq 1 ]; then
    do_uninstall "$MANIFEST"
    exit 0
fi

# ---- build ------------------------------------------------------------------------------------

command -v "$PYTHON" >/dev/null 2>&1 || die "no Python interpreter '$PYTHON' (give --python)"
PY_VERSION="$("$PYTHON" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"
"$PYTHON" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 9) else 1)' || die "Python >= 3.9 needed, $PYTHON is $PY_VERSION"
CARGO="${CARGO:-cargo}"
command -v "$CARGO" >/dev/null 2>&1 || die "cargo not found (install Rust: rustup)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"

note "building the CLI (profile $PROFILE)"
(cd "$ROOT" && "$CARGO" build --quiet --locked --profile "$PROFILE" -p robomach-postproc --bin robomach)
CLI_BUILT="$TARGET/$PROFILE_DIR/robomach"
[ -x "$CLI_BUILT" ] || die "the build did not produce $CLI_BUILT"

MATURIN="${MATURIN:-}"
if [ -z "$MATURIN" ]; then
    if command -v maturin >/dev/null 2>&1; then
        MATURIN="maturin"
    else
        BUILD_VENV="$TARGET/installer-venv"
        [ -x "$BUILD_VENV/bin/maturin" ] || {
            note "installing maturin into $BUILD_VENV (build tool only)"
            "$PYTHON" -m venv "$BUILD_VENV"
            "$BUILD_VENV/bin/python" -m pip install --quiet "maturin>=1.9.4,<2"
        }
        MATURIN="$BUILD_VENV/bin/maturin"
    fi
fi
note "building the wheel (profile $PROFILE)"
WHEEL_OUT="$TARGET/wheels/installer-$PROFILE"
rm -rf -- "$WHEEL_OUT"
(cd "$ROOT" && "$MATURIN" build --quiet --strip --profile "$PROFILE" --manifest-path plugin/Cargo.toml --interpreter "$PYTHON" --out "$WHEEL_OUT")
WHEEL="$(ls "$WHEEL_OUT"/robomach-*.whl 2>/dev/null | head -n 1)"
[ -n "$WHEEL" ] || die "maturin did not produce a wheel in $WHEEL_OUT"

# What this install is: the CLI, the wheel's content (not its zip timestamps, nor the SBOM maturin
# stamps with a fresh uuid and time, nor the RECORD that hashes it) and the adapters.
WHEEL_HASH="$("$PYTHON" - "$WHEEL" <<'PY'
import hashlib, sys, zipfile
h = hashlib.sha256()
with zipfile.ZipFile(sys.argv[1]) as z:
    for name in sorted(z.namelist()):
        if ".dist-info/sboms/" in name or name.endswith(".dist-info/RECORD"):
            continue
        h.update(name.encode() + b"\0" + z.read(name) + b"\0")
print(h.hexdigest())
PY
)"
ADAPTERS_HASH="$(cat "$ROOT/plugin/adapters/robodk/Robomach_Optimizing.py" "${SPRUTCAM_FILES[@]}" | (sha256sum 2>/dev/null || shasum -a 256) | cut -d' ' -f1)"
ARTIFACTS="cli=$(sha "$CLI_BUILT") wheel=$WHEEL_HASH adapters=$ADAPTERS_HASH"
OPTIONS="prefix=$PREFIX venv=$VENV robodk-posts=$POSTS sprutcam=$SPRUTCAM python=$PY_VERSION"

# ---- already installed? -----------------------------------------------------------------------

manifest_current() { # the manifest describes this very install and every file is intact
    local kind hash path
    grep -qxF "artifacts $ARTIFACTS" "$MANIFEST" || return 1
    grep -qxF "options $OPTIONS" "$MANIFEST" || return 1
    while IFS=' ' read -r kind hash path; do
        [ "$kind" = "file" ] || continue
        [ -e "$path" ] || [ -L "$path" ] || return 1
        [ -L "$path" ] || [ "$(sha "$path")" = "$hash" ] || return 1
    done <"$MANIFEST"
    return 0
}

# An adapter never overwrites a file that is not ours (listed in the current manifest).
ours() { [ -f "$MANIFEST" ] && awk -v p="$1" '$1 == "file" { sub(/^file [^ ]+ /, ""); if ($0 == p) found = 1 } END { exit !found }' "$MANIFEST"; }
conflict() { [ -e "$1" ] && ! ours "$1" && die "$1 exists and is not listed in a robomach manifest; move it away first"; return 0; }
[ -z "$POSTS" ] || conflict "$POSTS/Robomach_Optimizing.py"
if [ -n "$SPRUTCAM" ]; then
    for f in "${SPRUTCAM_FILES[@]}"; do conflict "$SPRUTCAM/$(basename "$f")"; done
fi

if [ -f "$MANIFEST" ]; then
    if manifest_current; then
        note "robomach is installed and up to date in $DEST (nothing changed)"
        exit 0
    fi
    note "replacing the previous install listed in $MANIFEST"
    do_uninstall "$MANIFEST"
fi

# ---- install ----------------------------------------------------------------------------------

ROOTS=("$DEST")
[ -z "$POSTS" ] || ROOTS+=("$POSTS")
[ -z "$SPRUTCAM" ] || ROOTS+=("$SPRUTCAM")
ROOTS+=("$(dirname "$MANIFEST")")

STATE="$(mktemp -d)"
trap 'rm -rf -- "$STATE"' EXIT

snapshot() { # every file/symlink (size, mtime, path) and directory under the roots, and the roots' existing ancestors
    local r a
    for r in "${ROOTS[@]}"; do
        [ ! -d "$r" ] || find "$r" \( -type f -o -type l \) -printf 'f %s %T@ %p\n' -o -type d -printf 'd - - %p\n'
        a="$r"
        while [ "$a" != "/" ] && [ "$a" != "." ]; do
            a="$(dirname "$a")"
            [ ! -d "$a" ] || printf 'd - - %s\n' "$a"
        done
    done | sort -u
}

snapshot >"$STATE/before"

if [ -n "$VENV" ]; then
    if [ ! -x "$VENV/bin/python" ]; then
        note "creating the virtual environment $VENV"
        "$PYTHON" -m venv "$VENV"
    fi
    VPY="$VENV/bin/python"
    "$VPY" -m pip install --quiet --no-input --disable-pip-version-check "$WHEEL"
    SITE="$("$VPY" -c 'import sysconfig; print(sysconfig.get_paths()["platlib"])')"
    BIN="$VENV/bin"
else
    mkdir -p -- "$PREFIX"
    "$PYTHON" -m pip install --quiet --no-input --disable-pip-version-check --no-warn-script-location --ignore-installed --prefix "$PREFIX" "$WHEEL"
    SITE="$("$PYTHON" -c 'import sys, sysconfig; p = sys.argv[1]; print(sysconfig.get_paths(vars={"base": p, "platbase": p})["platlib"])' "$PREFIX")"
    BIN="$PREFIX/bin"
fi
mkdir -p -- "$BIN"
cp -- "$CLI_BUILT" "$BIN/robomach.tmp.$$"
chmod 755 "$BIN/robomach.tmp.$$"
mv -f -- "$BIN/robomach.tmp.$$" "$BIN/robomach"

if [ -n "$POSTS" ]; then
    mkdir -p -- "$POSTS"
    # the site-packages the adapter imports robomach from ('#' cannot occur in it for sed)
    case "$SITE" in *'#'*) die "the site-packages path '$SITE' contains '#'" ;; esac
    sed "s#@ROBOMACH_SITE_PACKAGES@#$SITE#" "$ROOT/plugin/adapters/robodk/Robomach_Optimizing.py" >"$POSTS/Robomach_Optimizing.py"
fi
if [ -n "$SPRUTCAM" ]; then
    mkdir -p -- "$SPRUTCAM"
    cp -- "${SPRUTCAM_FILES[@]}" "$SPRUTCAM/"
fi
mkdir -p -- "$(dirname "$MANIFEST")"

snapshot >"$STATE/after"

# ---- manifest -----------------------------------------------------------------------------------

{
    echo "# robomach install manifest (installer/install.sh): --uninstall removes the files (if unchanged) and then the directories (if empty) listed here."
    echo "version 1"
    echo "options $OPTIONS"
    echo "artifacts $ARTIFACTS"
    # new files and symlinks (not the manifest itself)
    comm -13 <(awk '$1 == "f" { sub(/^f [^ ]+ [^ ]+ /, ""); print }' "$STATE/before" | sort) \
        <(awk '$1 == "f" { sub(/^f [^ ]+ [^ ]+ /, ""); print }' "$STATE/after" | sort) |
        while IFS= read -r path; do
            [ "$path" != "$MANIFEST" ] || continue
            if [ -L "$path" ]; then echo "file - $path"; else echo "file $(sha "$path") $path"; fi
        done
    # new directories
    comm -13 <(awk '$1 == "d" { sub(/^d - - /, ""); print }' "$STATE/before" | sort) \
        <(awk '$1 == "d" { sub(/^d - - /, ""); print }' "$STATE/after" | sort) |
        while IFS= read -r path; do echo "dir - $path"; done
    # files that existed and were changed (pip upgrading a package of an existing venv): kept on uninstall
    comm -12 <(awk '$1 == "f" { sub(/^f /, ""); print }' "$STATE/before" | sort) \
        <(awk '$1 == "f" { sub(/^f /, ""); print }' "$STATE/after" | sort) >"$STATE/same"
    comm -23 <(awk '$1 == "f" { sub(/^f [^ ]+ [^ ]+ /, ""); print }' "$STATE/before" | sort) \
        <(sed 's/^[^ ]* [^ ]* //' "$STATE/same" | sort) |
        while IFS= read -r path; do [ -e "$path" ] && echo "modified - $path"; done
} >"$MANIFEST.tmp"
mv -f -- "$MANIFEST.tmp" "$MANIFEST"

n_files="$(grep -c '^file ' "$MANIFEST" || true)"
note "installed robomach into $DEST ($n_files files; manifest $MANIFEST)"
note "CLI: $BIN/robomach"
if [ -n "$PREFIX" ]; then note "Python: PYTHONPATH=$SITE $PYTHON -c 'import robomach'"; else note "Python: $VENV/bin/python -c 'import robomach'"; fi
[ -z "$POSTS" ] || note "RoboDK post: $POSTS/Robomach_Optimizing.py (set VENDOR_POST in it)"
