#!/usr/bin/env bash
# xdimlib's one entry point. Sets up .venv from requirements.lock on first use, then:
#   ./run_all.sh --test                     the test suite (what CI runs)
#   ./run_all.sh --quick|--default|--paper  the notebook pipeline at that budget [--jobs N] [--seeds N] [--only NAME]
#                                           [--scheduler local|tcp://HOST:8786] (runs on a Dask cluster)
#   ./run_all.sh --confirm [--quick]        the confirmatory protocol's notebooks (notebooks/confirm, docs/protocol.md)
#                                           at its budget, or as a quick smoke test; the same options
#   ./run_all.sh --swimmer [--quick]        the second task family's notebooks (notebooks/swimmer): imitation between
#                                           N-link swimmers at the default budget, or as a quick smoke test
#   ./run_all.sh --lab [--port N] [--ip ADDR] [--notebook-dir DIR] [-- JUPYTER_ARGS]
#                                           JupyterLab on notebooks/ with the project kernel, on 127.0.0.1:8888
#                                           unless told otherwise (--allow-root only as root; the URL printed)
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$PWD
VENV=$ROOT/.venv
PY=$VENV/bin/python
KERNEL=xdimlib

die() { echo "run_all.sh: $*" >&2; exit 2; }

setup() {
  local stamp=$VENV/.xdimlib-lock
  local want
  want=$(cat requirements.lock pyproject.toml | sha256sum | cut -d' ' -f1)
  if [[ -x $PY && -f $stamp && $(cat "$stamp") == "$want" ]]; then return; fi
  echo "run_all.sh: setting up $VENV from requirements.lock (first use; a few minutes)"
  [[ -x $PY ]] || python3 -m venv "$VENV"
  # (pip warns about local package folders some machines configure but lack: noise, filtered out)
  "$PY" -m pip install -q --disable-pip-version-check -r requirements.lock 2>&1 | { grep -v "^WARNING: Location" || true; }
  "$PY" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e . 2>&1 \
    | { grep -v "^WARNING: Location\|^ *\(Building\|Installing\|Preparing\)" || true; } >/dev/null
  "$PY" -m ipykernel install --sys-prefix --name "$KERNEL" --display-name "xdimlib (.venv)" >/dev/null
  install_git_filter
  echo "$want" > "$stamp"
}

# nbstripout as this repository's git filter: .git/config only; the attributes (which files) are the committed
# .gitattributes, which nbstripout leaves as it is. Nothing outside this repository is touched.
install_git_filter() {
  local top
  top=$(git rev-parse --show-toplevel 2>/dev/null) || return 0  # not a git checkout (an unpacked archive)
  [[ $top == "$(pwd -P)" ]] || return 0  # inside another project's repository: leave its config alone
  "$VENV/bin/nbstripout" --install --attributes .gitattributes \
    || echo "run_all.sh: could not install the nbstripout git filter: outputs in notebooks/ are not stripped on commit" >&2
}

run_tests() {
  setup
  local rc=0
  # one pytest worker per core (pytest-xdist; `-n 0` after --test runs them in this process)
  "$PY" -m pytest -q -n auto --dist worksteal "$@" || rc=$?
  if [[ $rc == 5 ]]; then echo "run_all.sh: pytest collected no tests: failing" >&2; exit 1; fi
  exit $rc
}

# The progress lines a notebook prints (xdimlib.core.progress), as they come: on a terminal one line redrawn in
# place, elsewhere (a log, tee, CI) line by line. The notebook prints one at least every $XDIM_PROGRESS_INTERVAL s.
show_progress() {
  local log=$1 pid=$2 line
  local pattern=': [0-9]+/[0-9]+ (runs|steps)|: [0-9.]+[kM]?/[0-9.]+[kM]? steps'
  if [[ -t 1 ]]; then
    tail -n +1 -F --pid="$pid" "$log" 2>/dev/null | grep --line-buffered -E "$pattern" \
      | while IFS= read -r line; do printf '\r\033[K  %s' "${line:0:$(( ${COLUMNS:-120} - 3 ))}"; done || true
    printf '\r\033[K'
  else
    tail -n +1 -F --pid="$pid" "$log" 2>/dev/null | grep --line-buffered -E "$pattern" | sed -u 's/^/  /' || true
  fi
}

run_pipeline() {
  local budget=$1 set=$2; shift 2
  local dir=notebooks${set:+/$set}
  local jobs="" seeds="" only="" scheduler=""
  while [[ $# -gt 0 ]]; do
    case $1 in
      --jobs) [[ $# -ge 2 ]] || die "--jobs needs a number"; jobs=$2; shift 2 ;;
      --seeds) [[ $# -ge 2 ]] || die "--seeds needs a number"; seeds=$2; shift 2 ;;
      --only) [[ $# -ge 2 ]] || die "--only needs a notebook name"; only=$2; shift 2 ;;
      --scheduler) [[ $# -ge 2 ]] || die "--scheduler needs 'local' or an address"; scheduler=$2; shift 2 ;;
      *) die "unknown option for --${set:-$budget}: $1" ;;
    esac
  done
  setup
  # a notebook's progress line at least every 10 s for a terminal's live line, every minute for a log
  if [[ -t 1 ]]; then export XDIM_PROGRESS_INTERVAL=${XDIM_PROGRESS_INTERVAL:-10}; fi
  "$PY" -m xdimlib.pipeline.parameters --budget "$budget" ${jobs:+--jobs "$jobs"} ${seeds:+--seeds "$seeds"} ${scheduler:+--scheduler "$scheduler"} || exit 2
  [[ -z $only || -f $dir/$only.ipynb ]] || die "--only: no notebook named $only in $dir/"
  local figures=$ROOT/figures
  [[ $budget == quick ]] && figures=$ROOT/figures/quick
  local executed=$figures/notebooks${set:+/$set}
  mkdir -p "$executed"
  # the pipeline efficiency's bound: one core's raw mj_step rate, measured before anything runs
  local raw t0
  raw=$("$PY" -m xdimlib.plan --raw-rate)
  t0=$(date +%s.%N)
  local start=$SECONDS
  local ran=0
  shopt -s nullglob
  for nb in "$dir"/[0-9][0-9]_*.ipynb; do
    local name
    name=$(basename "$nb" .ipynb)
    [[ -n $only && $name != "$only" ]] && continue
    echo "run_all.sh: [$budget] ${set:+$set/}$name"
    local args=(-p budget "$budget" -p figures_dir "$figures")
    [[ -n $jobs ]] && args+=(-p jobs "$jobs")
    [[ -n $seeds ]] && args+=(-p seeds "$seeds")  # seeds per row, a parameter of every notebook
    [[ -n $scheduler ]] && args+=(-p scheduler "$scheduler")
    local log=$executed/$name.log nb_start=$SECONDS nb_t0
    nb_t0=$(date +%s.%N)
    "$PY" -m papermill --no-progress-bar --log-output -k "$KERNEL" "${args[@]}" "$nb" "$executed/$name.ipynb" \
      > "$log" 2>&1 &
    local pid=$!
    show_progress "$log" "$pid"
    if ! wait "$pid"; then
      echo "run_all.sh: notebook $name failed; the failing cell and its error:" >&2
      grep -A 30 -E "PapermillExecutionError|Exception encountered at" "$executed/$name.log" | head -n 40 >&2 \
        || tail -n 40 "$executed/$name.log" >&2
      echo "run_all.sh: full log: $executed/$name.log; executed notebook: $executed/$name.ipynb" >&2
      exit 1
    fi
    "$PY" -m xdimlib.plan --summary "$name" --since "$nb_t0" --wall "$((SECONDS - nb_start))" | sed 's/^/run_all.sh: /'
    ran=$((ran + 1))
  done
  if [[ $ran == 0 ]]; then
    echo "run_all.sh: no notebooks in $dir/ yet; ran the environment benchmark instead:"
    "$VENV/bin/xdim" bench envs --repeats 3
  fi
  echo "run_all.sh: ran $ran notebook(s) at budget '$budget' in $((SECONDS - start)) s"
  if [[ $ran -gt 0 && ( -z $scheduler || $scheduler == local ) ]]; then  # a remote cluster's cores are not known here
    "$PY" -m xdimlib.plan --efficiency --since "$t0" --wall "$((SECONDS - start))" --cores "${jobs:-$(nproc)}" \
      --raw "$raw" | sed 's/^/run_all.sh: /'
  fi
  echo "run_all.sh: tables and figures in $figures, executed notebooks in $executed, runs in ${XDIM_RESULTS:-$ROOT/results}"
}

# JupyterLab's first start asks "Would you like to get notified about official Jupyter news?". This environment's
# default is never to fetch them: a file in overrides.d of the .venv's application settings, which JupyterLab reads
# before an overrides.json and the user's own settings (so a user's choice still wins), and nothing in $HOME.
lab_defaults() {
  local dir=$VENV/share/jupyter/lab/settings/overrides.d
  mkdir -p "$dir"
  echo '{"@jupyterlab/apputils-extension:notification": {"fetchNews": "false"}}' > "$dir/xdimlib.json"
}

# JupyterLab marks a notebook with outputs it did not sign itself "not trusted" (and hides its HTML outputs): sign
# the project's notebooks and the pipeline's executed ones, which run_all.sh's own runs wrote. Signing stores a hash
# in the notary's database and leaves the files as they are; a notebook changed since is untrusted until the next
# start signs it again. The arguments are the notary's settings, the same as the server's.
trust_notebooks() {
  local nb found=()
  for nb in {notebooks,figures/notebooks,figures/quick/notebooks}{,/confirm,/swimmer}/*.ipynb; do
    if [[ -f $nb ]]; then found+=("$nb"); fi
  done
  [[ ${#found[@]} -gt 0 ]] || return 0
  "$VENV/bin/jupyter" trust "$@" "${found[@]}" >/dev/null \
    || echo "run_all.sh: could not sign the notebooks: JupyterLab shows them as not trusted" >&2
}

run_lab() {
  local port=8888 ip=127.0.0.1 dir=notebooks
  while [[ $# -gt 0 ]]; do
    case $1 in
      --port) [[ $# -ge 2 ]] || die "--port needs a number"; port=$2; shift 2 ;;
      --ip) [[ $# -ge 2 ]] || die "--ip needs an address"; ip=$2; shift 2 ;;
      --notebook-dir) [[ $# -ge 2 ]] || die "--notebook-dir needs a folder"; dir=$2; shift 2 ;;
      --) shift; break ;;  # the rest goes to jupyter lab as it is
      *) die "unknown option for --lab: $1 (jupyter's own options go after --)" ;;
    esac
  done
  [[ $port =~ ^[0-9]{1,5}$ ]] && ((10#$port >= 1 && 10#$port <= 65535)) \
    || die "--port must be a whole number from 1 to 65,535, got '$port'"
  port=$((10#$port))
  [[ -n $ip && $ip != *[[:space:]/]* ]] || die "--ip must be an address or host name such as 127.0.0.1 or 0.0.0.0, got '$ip'"
  [[ -d $dir ]] || die "--notebook-dir must be an existing folder, got '$dir'"
  setup
  lab_defaults
  # the notary's signatures and key in .venv, not in the user's Jupyter data folder (their default)
  local notary=(--NotebookNotary.db_file="$VENV/share/jupyter/nbsignatures.db"
                --NotebookNotary.secret_file="$VENV/share/jupyter/notebook_secret")
  trust_notebooks "${notary[@]}"
  local args=(--no-browser --notebook-dir="$dir" --ip="$ip" --port="$port" --ServerApp.port_retries=0 "${notary[@]}")
  if [[ $(id -u) == 0 ]]; then args+=(--allow-root); fi  # jupyter refuses to start as root without it
  local host=$ip
  if [[ $ip == 0.0.0.0 || $ip == :: ]]; then host="<this machine's address>"
  elif [[ $ip == *:* ]]; then host="[$ip]"; fi  # an IPv6 address
  echo "run_all.sh: JupyterLab on http://$host:$port/lab with the kernel 'xdimlib (.venv)': open the URL with" \
    "the token that jupyter prints below (--port N, --ip ADDR to change; Ctrl-C stops it)"
  exec "$VENV/bin/jupyter" lab "${args[@]}" "$@"
}

case ${1:-} in
  --test) shift; run_tests "$@" ;;
  --quick|--default|--paper) b=${1#--}; shift; run_pipeline "$b" "" "$@" ;;
  --confirm|--swimmer) set=${1#--}; shift; b=default; if [[ ${1:-} == --quick ]]; then b=quick; shift; fi
    run_pipeline "$b" "$set" "$@" ;;
  --lab) shift; run_lab "$@" ;;
  *) die "usage: ./run_all.sh --test [pytest args] | --quick|--default|--paper [--jobs N] [--seeds N] [--only NAME] [--scheduler local|ADDRESS] | --confirm|--swimmer [--quick] [the same options] | --lab [--port N] [--ip ADDR] [--notebook-dir DIR] [-- JUPYTER_ARGS]" ;;
esac
