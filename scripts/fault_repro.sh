#!/usr/bin/env bash
# Issue 13's seven data-loss and corruption cases against the mocapdb on PATH, one line each
# (PATH=.venv/bin:$PATH bash scripts/fault_repro.sh). tests/test_faults.py holds them as tests.
set -u
W=$(mktemp -d); cd "$W"
M=mocapdb
$M synth --out g --subjects 2 --conditions lying,standing --seconds 8 >/dev/null
$M ingest lib g/S01_crawl_standing.bvh --condition standing --subject S01 >/dev/null
$M ingest lib g/S02_crawl_standing.bvh --condition standing --subject S02 >/dev/null
# 1 concurrent ingests of the same file
cp -r lib lib1
( $M ingest lib1 g/S01_crawl_lying.bvh --condition lying --subject S01 >/dev/null 2>&1; echo "a=$?" >> c1 ) &
( $M ingest lib1 g/S01_crawl_lying.bvh --condition lying --subject S01 >/dev/null 2>&1; echo "b=$?" >> c1 ) &
wait
n=$(python3 -c "
from mocapdb.store import Store; t=Store.open('lib1').table('clips'); print(len(t))")
$M verify lib1 >/dev/null 2>&1; v=$?
echo "1 concurrent same-file ingests: exits $(tr '\n' ' ' < c1)clips=$n (3 expected) verify=$v"
# 2 lost delta log file, then another ingest
cp -r lib lib2
before=$(python3 -c "from mocapdb.store import Store; print(len(Store.open('lib2').table('segments', 2)))")
last=$(ls lib2/segments/_delta_log/*.json | sort | tail -1); rm "$last"
$M ingest lib2 g/S02_crawl_lying.bvh --condition lying --subject S02 >/dev/null 2>err2; i=$?
after=$(python3 -c "from mocapdb.store import Store; print(len(Store.open('lib2').table('segments', 2)))" 2>/dev/null)
$M verify lib2 >/dev/null 2>&1; v=$?
echo "2 lost log file: ingest exit=$i ($(head -c 120 err2)) pinned v2 segments $before -> ${after:-unreadable}, verify=$v"
# 3 prune with a crafted manifest
cp -r lib lib3; echo victim > victim.txt
python3 - <<'PY'
import json; p='lib3/indexes/manifest.json'; m=json.load(open(p))
m['entries'].append({"name":"evil","file":"../../victim.txt","meta":"../../victim.txt","rows":"../../victim.txt","part":"l_arm","condition":"lying","digest":"x","spec_hash":"x","n":1,"kind":"flat","params":{}})
json.dump(m, open(p,'w'))
PY
$M index lib3 --prune >/dev/null 2>err3; i=$?
echo "3 crafted manifest + prune: exit=$i victim $( [ -f victim.txt ] && echo kept || echo DELETED ) ($(head -c 100 err3))"
# 4 a pipe as BVH
cat g/S01_crawl_lying.bvh | timeout 20 $M info /dev/stdin >/dev/null 2>err4; i=$?
timeout 20 $M info /dev/zero >/dev/null 2>err4b; j=$?
mkfifo ff; (cat g/S01_crawl_lying.bvh > ff &) ; timeout 20 $M info ff >/dev/null 2>err4c; k=$?
echo "4 info (pipe) exit=$i fifo exit=$k /dev/zero exit=$j (124 = hang) ($(head -c 100 err4b))"
# 5 output over an input
$M simulate g/S01_crawl_lying.bvh --out rec.parquet >/dev/null
cp rec.parquet rec0.parquet
$M reconstruct lib rec.parquet --policy l_leg=standing,r_leg=standing --out swim.bvh --parquet rec.parquet >/dev/null 2>err5; i=$?
same=$(cmp -s rec.parquet rec0.parquet && echo intact || echo OVERWRITTEN)
echo "5 reconstruct --parquet = its input: exit=$i input $same ($(head -c 100 err5))"
# 6 modes
echo "6 modes (umask $(umask)): manifest $(stat -c %a lib/indexes/manifest.json) tags $(stat -c %a lib/_mocapdb/tags.json) index $(stat -c %a $(ls lib/indexes/*.faiss | head -1)) bvh $(stat -c %a swim.bvh)"
# 7 tag moves
$M tag lib paper --version 1 >/dev/null; $M tag lib paper --version 2 >/dev/null 2>err7; i=$?
echo "7 tag moved silently? second tag exit=$i now -> $(python3 -c "import json; print(json.load(open('lib/_mocapdb/tags.json'))['paper'])") ($(head -c 100 err7))"
rm -rf "$W"
