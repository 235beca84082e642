"""`packscan report`: what the batch report says, that its hashes verify against the
store, and that page one says so when the chain is broken or a self-check failed."""
from __future__ import annotations

import hashlib
import re
import shutil
import sqlite3
import subprocess
from pathlib import Path

import pytest

from packscan.cli import main
from packscan.store import DB_NAME, ResultStore
from tests.bench.batch_store import START, build_store, station

SHIPPED = str(Path(__file__).resolve().parents[3] / "config" / "recipes.toml")
HASH = re.compile(r"\b[0-9a-f]{64}\b")


def report(capsys, data: Path, out: Path, *extra: str) -> tuple[int, str, str]:
    code = main(["report", "--sku", "TEA-GIFT-250", "--from", str(START), "--to", str(START + 10_000),
                 "--out", str(out), "--data", str(data), "--recipes", SHIPPED, *extra])
    stdout, stderr = capsys.readouterr()
    return code, stdout, stderr


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    """60 results of TEA-GIFT-250 and 6 of another SKU between them."""
    data = tmp_path_factory.mktemp("batch") / "data"
    ids = build_store(data, 60, other_every=10)
    return data, ids


def stored_hashes(data: Path, ids: list[int]) -> list[str]:
    store = ResultStore(data, readonly=True)
    try:
        assert store.verify()[0]
        by_id = {r["id"]: r["hash"] for r in store.query()}
    finally:
        store.close()
    return [by_id[i] for i in ids]


def test_html_report_covers_the_sku_and_its_hashes_verify(capsys, tmp_path, batch):
    data, ids = batch
    out = tmp_path / "report.html"
    code, stdout, err = report(capsys, data, out)
    assert code == 0 and err == "" and "60 results of TEA-GIFT-250" in stdout
    text = out.read_text(encoding="utf-8")
    hashes = stored_hashes(data, ids)
    listed = [h for h in HASH.findall(text.split("Every covered result")[1])]
    assert listed[1:] == hashes  # listed[0] is the digest in the section's first sentence
    assert listed[0] == hashlib.sha256("\n".join(hashes).encode()).hexdigest()
    page_one = text.split("<h2>")[0]
    assert "Hash chain verified" in page_one and "HASH CHAIN BROKEN" not in page_one
    assert "line 3 station" in page_one and "TEA-GIFT-250" in page_one
    assert "GB 23350-2021 with Amendment 1" in page_one
    for part in ("Station, calibration and self-check", "Recipe, edition, rules and sources",
                 "as press reports it", "limit 30 %", "The worst parts", "Signatures",
                 "Inspector", "<svg", "data:image/png;base64,"):
        assert part in text, part


def test_pdf_report_has_every_page_and_hash(capsys, tmp_path, batch):
    if shutil.which("pdftotext") is None:
        pytest.skip("pdftotext (Debian poppler-utils) not installed: make test installs it")
    data, ids = batch
    out = tmp_path / "report.pdf"
    code, _, err = report(capsys, data, out)
    assert code == 0 and err == "" and out.read_bytes().startswith(b"%PDF-")
    text = subprocess.run(["pdftotext", "-layout", str(out), "-"], capture_output=True, text=True,
                          check=True).stdout
    hashes = stored_hashes(data, ids)
    assert set(hashes) <= set(HASH.findall(text))
    page_one = subprocess.run(["pdftotext", "-f", "1", "-l", "1", str(out), "-"], capture_output=True,
                              text=True, check=True).stdout
    assert "Hash chain verified" in page_one and "TEA-GIFT-250" in page_one


def test_a_broken_chain_is_said_on_page_one(capsys, tmp_path, batch):
    data = tmp_path / "data"
    shutil.copytree(batch[0], data)
    with sqlite3.connect(data / DB_NAME) as db:  # someone raises a stored limit
        assert db.execute("UPDATE results SET figures = replace(figures, '\"void_limit\":30.0', "
                          "'\"void_limit\":35.0') WHERE id = 13").rowcount == 1
    out = tmp_path / "report.html"
    code, stdout, _ = report(capsys, data, out)
    page_one = out.read_text(encoding="utf-8").split("<h2>")[0]
    assert code == 0 and "HASH CHAIN BROKEN" in stdout
    assert "HASH CHAIN BROKEN: row 13: content does not match its hash (edited)" in page_one
    assert "do not match their stored hash or chain: row(s) 13" in page_one
    assert "Hash chain verified" not in page_one


def test_a_failed_self_check_in_the_period_is_said_on_page_one(capsys, tmp_path):
    data = tmp_path / "data"
    build_store(data, 30, self_check=lambda i: station("failed", False) if 10 <= i < 15 else station())
    out = tmp_path / "report.html"
    code, _, _ = report(capsys, data, out)
    page_one = out.read_text(encoding="utf-8").split("<h2>")[0]
    assert code == 0
    assert "REFERENCE-BOX SELF-CHECK FAILED OR STALE IN THE PERIOD: 5 result(s) under a failed self-check" in page_one


def test_the_period_is_t1_inclusive_t2_exclusive(capsys, tmp_path, batch):
    data, ids = batch
    out = tmp_path / "r.html"
    code = main(["report", "--sku", "TEA-GIFT-250", "--from", str(START + 5), "--to", str(START + 15),
                 "--out", str(out), "--data", str(data), "--recipes", SHIPPED])
    assert code == 0 and "10 results of TEA-GIFT-250" in capsys.readouterr().out


def test_worst_parts_show_their_capture_or_say_it_was_not_kept(capsys, tmp_path, batch):
    data = tmp_path / "data"
    shutil.copytree(batch[0], data)
    shutil.rmtree(data / "captures")  # pruned, or lost
    out = tmp_path / "r.html"
    code, _, _ = report(capsys, data, out, "--worst", "3")
    text = out.read_text(encoding="utf-8")
    assert code == 0 and text.count("(capture not kept)") == 3 and "data:image/png" not in text


@pytest.mark.parametrize("argv,message", [
    (["--out", "r.txt"], "report: --out: r.txt: unknown format (allowed: .pdf, .html)"),
    (["--out", "nowhere/r.pdf"], "report: --out: nowhere is not a folder"),
    (["--out", "r.pdf", "--from", "yesterday"], "--from: 'yesterday' is not a time"),
    (["--out", "r.pdf", "--from", "2026-12-18", "--to", "2026-12-01"], "report: --to must be after --from"),
    (["--out", "r.pdf", "--data", "missing"], "no results store (results.sqlite3) here"),
])
def test_errors_are_one_line(capsys, tmp_path, monkeypatch, batch, argv, message):
    monkeypatch.chdir(tmp_path)
    args = {"--from": str(START), "--data": str(batch[0]), **dict(zip(argv[::2], argv[1::2]))}
    code = main(["report", "--sku", "TEA-GIFT-250", "--recipes", SHIPPED,
                 *[x for kv in args.items() for x in kv]])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1 and message in err, err


def test_chinese_recipe_names_are_drawn(capsys, tmp_path):
    """The shipped TEA-WUYI-150 (武夷岩茶, a named tea: k 20): the CJK font is embedded."""
    if shutil.which("pdftotext") is None:
        pytest.skip("pdftotext (Debian poppler-utils) not installed: make test installs it")
    data = tmp_path / "data"
    build_store(data, 5, sku="TEA-WUYI-150", index=7, keep_rejects=False)
    out = tmp_path / "r.pdf"
    code = main(["report", "--sku", "TEA-WUYI-150", "--from", str(START), "--out", str(out),
                 "--data", str(data), "--recipes", SHIPPED])
    assert code == 0
    page_one = subprocess.run(["pdftotext", "-f", "1", "-l", "1", str(out), "-"], capture_output=True,
                              text=True, check=True).stdout
    assert "武夷岩茶 gift tin, 150 g" in page_one
