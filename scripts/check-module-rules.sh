#!/usr/bin/env bash
# Checks the module rules of docs/design.md §3 on the #include lines of a source tree:
#   - runtime/core includes only the C++ standard library, GLM and its own headers;
#   - OpenXR headers appear only in xr/ and runtime/app (and the tests of xr);
#   - Vulkan and GLFW headers only in render/, xr/ and runtime/app (and the tests of those);
#   - a module includes PoseSynth headers only of the modules below it in the DAG;
#   - no module (tests aside) includes a private header (a file under src/) of another module.
# Usage: check-module-rules.sh [ROOT]   (default: the repository this script is in)
# Prints one `file:line: message` per violation and exits 1 if there is any.
set -euo pipefail

root=${1:-"$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"}
cd "$root"

# Standard headers of C++20 (and the C headers in their <cname> form) that core may use.
std_headers=" algorithm any array atomic barrier bit bitset cassert cctype cerrno cfenv cfloat charconv
chrono cinttypes climits clocale cmath codecvt compare complex concepts condition_variable coroutine
csetjmp csignal cstdarg cstddef cstdint cstdio cstdlib cstring ctime cuchar cwchar cwctype deque
exception execution filesystem format forward_list fstream functional future initializer_list iomanip
ios iosfwd iostream istream iterator latch limits list locale map memory memory_resource mutex new
numbers numeric optional ostream queue random ranges ratio regex scoped_allocator semaphore set
shared_mutex source_location span sstream stack stdexcept stop_token streambuf string string_view
syncstream system_error thread tuple type_traits typeindex typeinfo unordered_map unordered_set utility
valarray variant vector version "
std_headers=${std_headers//$'\n'/ }

# Which PoseSynth modules (posesynth/<module>/...) each folder may include; sets `allowed`.
set_allowed_modules() {
    case "$1" in
        runtime/core/*) allowed="core" ;;
        runtime/ik/converter/*) allowed="core ik config tomlread" ;;  # the ik converter's factory
        runtime/ik/*) allowed="core ik" ;;
        runtime/net/*) allowed="core net" ;;
        runtime/recording/*) allowed="core recording" ;;
        avatars/*) allowed="core avatars" ;;
        config/tomlread/*) allowed="core tomlread" ;;
        config/*) allowed="core ik avatars tomlread config" ;;
        xr/sim/*) allowed="core ik avatars recording tomlread xrsim" ;;
        xr/*) allowed="core xr" ;;
        render/*) allowed="core avatars render" ;;
        *) allowed="*" ;;  # runtime/app, tests: the composition root may use everything
    esac
}

# The module folder a file belongs to (the longest matching root), or "" for tests and others.
module_root_of() {
    local r
    for r in config/tomlread xr/sim runtime/core runtime/ik/converter runtime/ik runtime/net runtime/recording runtime/app \
        avatars config xr render; do
        if [[ $1 == "$r"/* ]]; then
            echo "$r"
            return
        fi
    done
    echo ""
}
module_roots="config/tomlread xr/sim runtime/core runtime/ik/converter runtime/ik runtime/net runtime/recording runtime/app avatars config xr render"

may_use_openxr() {
    case "$1" in xr/* | runtime/app/* | tests/xr/*) return 0 ;; *) return 1 ;; esac
}
may_use_vulkan() {
    case "$1" in xr/* | render/* | runtime/app/* | tests/xr/* | tests/render/* | tests/e2e/*) return 0 ;; *) return 1 ;; esac
}

violations=0
report() {
    echo "$1:$2: $3"
    violations=$((violations + 1))
}

dirs=()
for d in runtime avatars config xr render tests; do [[ -d $d ]] && dirs+=("$d"); done
[[ ${#dirs[@]} -gt 0 ]] || { echo "check-module-rules: no module folders under $root" >&2; exit 1; }

# One grep over every source file: "file:line:#include ..." per include line.
mapfile -d '' files < <(find "${dirs[@]}" -type f \( -name '*.hpp' -o -name '*.h' -o -name '*.cpp' -o -name '*.cc' -o -name '*.inl' \) -print0 | sort -z)
current=""
while IFS=: read -r file line text; do
    if [[ $file != "$current" ]]; then
        current=$file
        set_allowed_modules "$file"
        own_root=$(module_root_of "$file")
    fi
    # The included name and its delimiter: <name> or "name".
    if [[ $text =~ include[[:space:]]*\<([^\>]+)\> ]]; then
        name=${BASH_REMATCH[1]} quoted=0
    elif [[ $text =~ include[[:space:]]*\"([^\"]+)\" ]]; then
        name=${BASH_REMATCH[1]} quoted=1
    else
        continue
    fi

    case "$name" in
        openxr/*)
            may_use_openxr "$file" ||
                report "$file" "$line" "OpenXR header <$name> outside xr/ and runtime/app"
            ;;
        vulkan/* | GLFW/* | volk.h)
            may_use_vulkan "$file" ||
                report "$file" "$line" "Vulkan/GLFW header <$name> outside render/, xr/ and runtime/app"
            ;;
    esac

    if [[ $name =~ ^posesynth/([a-z_]+)/ ]]; then
        module=${BASH_REMATCH[1]}
        if [[ $allowed != "*" && " $allowed " != *" $module "* ]]; then
            report "$file" "$line" "includes $name: this module may include only posesynth/{${allowed// /,}}/"
        fi
    fi

    # A quoted name that is not next to the file nor in its own module, but is a private header in
    # another module's src/: the include path reaches into that module's insides.
    if [[ $quoted == 1 && -n $own_root && $name != posesynth/* && ! -f "${file%/*}/$name" &&
        ! -f "$own_root/src/$name" ]]; then
        for r in $module_roots; do
            [[ $r == "$own_root" ]] && continue
            if [[ -f "$r/src/$name" ]]; then
                report "$file" "$line" "includes \"$name\", a private header of $r/src/: use a public header of $r"
                break
            fi
        done
    fi
    if [[ $quoted == 1 && $name == *../*/src/* && -n $own_root ]]; then
        report "$file" "$line" "includes \"$name\" through a relative path into another module's src/"
    fi

    if [[ $file == runtime/core/* ]]; then
        if [[ $name == posesynth/core/* || $name == glm/* ]]; then
            :
        elif [[ $quoted == 1 && -f "${file%/*}/$name" ]]; then
            :  # a private header next to the source
        elif [[ $quoted == 0 && $std_headers == *" $name "* ]]; then
            :
        else
            report "$file" "$line" "runtime/core includes $name: only the standard library, GLM and posesynth/core/ are allowed"
        fi
    fi
done < <(((${#files[@]} > 0)) && grep -n -H -E '^[[:space:]]*#[[:space:]]*include' "${files[@]}" || true)

if ((violations > 0)); then
    echo "check-module-rules: $violations violation(s) of the module rules (docs/design.md §3)" >&2
    exit 1
fi
echo "check-module-rules: OK"
