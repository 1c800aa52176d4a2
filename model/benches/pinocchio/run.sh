#!/usr/bin/env bash
# Builds and runs bench.cpp against Pinocchio from PyPI (pin==4.1.0; headers and libraries
# are in the wheel, Eigen's and urdfdom's headers in cmeel-eigen and
# cmeel-urdfdom-headers), -O3, in a venv under
# ${PIN_VENV:-/tmp/pin-venv}. Usage: model/benches/pinocchio/run.sh
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="${PIN_VENV:-/tmp/pin-venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q pin==4.1.0 cmeel-eigen cmeel-urdfdom-headers
prefix="$("$venv/bin/python" -c 'import cmeel, sys; print(cmeel.__path__[0] + ".prefix")' 2>/dev/null \
    || ls -d "$venv"/lib/python3*/site-packages/cmeel.prefix)"
exe="$venv/pinocchio-bench"
c++ -O3 -DNDEBUG -std=c++17 \
    -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS \
    -DBOOST_FUSION_INVOKE_MAX_ARITY=12 -DPINOCCHIO_WITH_URDFDOM -DPINOCCHIO_URDFDOM_HEADERS_MAJOR_VERSION=3 \
    -DPINOCCHIO_URDFDOM_HEADERS_MINOR_VERSION=0 -DPINOCCHIO_URDFDOM_HEADERS_PATCH_VERSION=0 "$here/bench.cpp" -o "$exe" \
    -I"$prefix/include" -I"$prefix/include/eigen3" -I"$prefix/include/urdfdom_headers" -I"$prefix/include/urdfdom" \
    -L"$prefix/lib" -Wl,-rpath,"$prefix/lib" -lpinocchio_default -lpinocchio_parsers
exec "$exe" "$here/../../robots/ur5.urdf"
