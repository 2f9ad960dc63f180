"""The persistent parameter store: restarts, atomic writes under SIGKILL, corrupt stores, locking."""
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from autopilot.params import ParamDef, Params, ParamStore, ParamType, core
from autopilot.params.storage import STORE_FILE, atomic_write_text


def boot(directory, definitions=core.PARAMS):
    """A vehicle start: a fresh Params on the store (close() it to 'power off')."""
    return Params(definitions, store=directory)


def test_a_value_set_survives_a_restart(tmp_path):
    p = boot(tmp_path)
    p["FS_GCS_TIMEOUT"] = 4.0
    p["FRAME_CONFIG"] = 7
    p.close()
    q = boot(tmp_path)
    assert q["FS_GCS_TIMEOUT"] == 4.0 and q["FRAME_CONFIG"] == 7 and q["WPNAV_SPEED"] == 50.0
    assert q.store.messages == []


def test_only_values_that_differ_from_defaults_are_stored(tmp_path):
    p = boot(tmp_path)
    p["FS_GCS_TIMEOUT"] = 4.0
    p["WPNAV_SPEED"] = 30.0
    p["WPNAV_SPEED"] = 50.0                 # back to its default: no longer stored
    body = [line.split()[0] for line in (tmp_path / STORE_FILE).read_text().splitlines()
            if not line.startswith("#")]
    assert body == ["FS_GCS_TIMEOUT", "STAT_BOOTCNT"]


def test_boot_count_counts_starts(tmp_path):
    for expected in (1, 2, 3):
        p = boot(tmp_path)
        assert p["STAT_BOOTCNT"] == expected
        p.close()


def test_reset_defaults_is_persisted(tmp_path):
    p = boot(tmp_path)
    p["FS_GCS_TIMEOUT"] = 4.0
    p.reset_defaults()
    p.close()
    q = boot(tmp_path)
    assert q["FS_GCS_TIMEOUT"] == 5.0 and q["STAT_BOOTCNT"] == 2


def test_load_file_is_persisted(tmp_path):
    f = tmp_path / "tune.parm"
    f.write_text("WPNAV_SPEED 35\nFS_GCS_ENABLE 4\n")
    p = boot(tmp_path / "store")
    p.load_file(f)
    p.close()
    q = boot(tmp_path / "store")
    assert q["WPNAV_SPEED"] == 35.0 and q["FS_GCS_ENABLE"] == 4


@pytest.mark.parametrize("content", [b"FS_GCS_TIMEOUT 4\nthis is not a parameter line\n",
                                     b"FS_GCS_TIMEOUT \xff\xfe\n",
                                     b"FS_GCS_TIMEOUT 4\nFS_GCS_TIMEOUT 3\n"])
def test_a_corrupt_store_is_moved_aside_reported_and_defaults_used(tmp_path, content, caplog):
    (tmp_path / STORE_FILE).write_bytes(content)
    with caplog.at_level("WARNING", logger="autopilot.params.storage"):
        p = boot(tmp_path)
    assert p["FS_GCS_TIMEOUT"] == 5.0 and p["STAT_BOOTCNT"] == 1
    assert p.store.messages == ["Param store corrupt, defaults used"]
    assert all(len(m) <= 50 for m in p.store.messages)       # fits one STATUSTEXT
    aside = list(tmp_path.glob(f"{STORE_FILE}.corrupt-*"))
    assert len(aside) == 1 and aside[0].read_bytes() == content
    assert "corrupt" in caplog.text and aside[0].name in caplog.text
    p["FS_GCS_TIMEOUT"] = 3.0                                 # the store works again afterwards
    p.close()
    assert boot(tmp_path)["FS_GCS_TIMEOUT"] == 3.0


def test_an_unreadable_store_is_reported_and_defaults_used(tmp_path):
    (tmp_path / STORE_FILE).mkdir()                           # a directory where the file should be
    p = boot(tmp_path)
    assert p["FS_GCS_TIMEOUT"] == 5.0
    assert p.store.messages == ["Param store corrupt, defaults used"]
    assert list(tmp_path.glob(f"{STORE_FILE}.corrupt-*"))


def test_unknown_or_invalid_stored_values_are_reported_and_skipped(tmp_path):
    (tmp_path / STORE_FILE).write_text("OLD_PARAM_GONE 3\nFS_GCS_TIMEOUT 4\nFS_GCS_ENABLE 9\n")
    p = boot(tmp_path)
    assert p["FS_GCS_TIMEOUT"] == 4.0 and p["FS_GCS_ENABLE"] == 2
    assert p.store.messages == ["Param OLD_PARAM_GONE unknown, skipped", "Param FS_GCS_ENABLE invalid, default used"]
    assert not list(tmp_path.glob(f"{STORE_FILE}.corrupt-*"))


def test_a_failed_store_write_changes_nothing(tmp_path, monkeypatch):
    p = boot(tmp_path)

    def full_disk(rows):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(p.store, "save", full_disk)
    heard = []
    p.subscribe(lambda n, v: heard.append(n))
    with pytest.raises(OSError):
        p["FS_GCS_TIMEOUT"] = 4.0
    assert p["FS_GCS_TIMEOUT"] == 5.0 and heard == []


@pytest.mark.slow    # two Python subprocesses
def test_a_second_process_cannot_open_a_store_in_use(tmp_path):
    opener = [sys.executable, "-c", "import sys; from autopilot.params import ParamStore; ParamStore(sys.argv[1])",
              str(tmp_path)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    p = boot(tmp_path)
    refused = subprocess.run(opener, capture_output=True, text=True, env=env, timeout=30)
    assert refused.returncode != 0 and "StoreLockedError" in refused.stderr and "in use" in refused.stderr
    p.close()
    assert subprocess.run(opener, env=env, timeout=30).returncode == 0      # free again once closed


def test_a_reboot_in_the_same_process_opens_the_store_before_the_old_params_is_dropped(tmp_path):
    p = boot(tmp_path)
    p["WPNAV_SPEED"] = 20.0
    p = boot(tmp_path)                                        # the old Params is still alive here
    assert p["WPNAV_SPEED"] == 20.0 and p["STAT_BOOTCNT"] == 2


def test_the_same_store_object_serves_a_reboot(tmp_path):
    with ParamStore(tmp_path) as store:
        p = Params(core.PARAMS, store=store)
        p["WPNAV_SPEED"] = 20.0
        q = Params(core.PARAMS, store=store)                  # what a reboot does
        assert q["WPNAV_SPEED"] == 20.0 and q["STAT_BOOTCNT"] == 2


def test_atomic_write_leaves_no_temp_file_and_replaces(tmp_path):
    target = tmp_path / "f.txt"
    atomic_write_text(target, "one\n")
    atomic_write_text(target, "two\n")
    assert target.read_text() == "two\n" and [x.name for x in tmp_path.iterdir()] == ["f.txt"]


def test_stale_temp_files_from_a_killed_writer_are_removed(tmp_path):
    (tmp_path / f"{STORE_FILE}.tmp-abc123").write_text("FS_GCS_TIM")     # torn, never renamed
    boot(tmp_path).close()
    assert not list(tmp_path.glob(f"{STORE_FILE}.tmp-*"))


WRITER = textwrap.dedent("""
    import sys
    from autopilot.params import Params, core
    p = Params(core.PARAMS, store=sys.argv[1])
    i = 0
    while True:
        i += 1
        # Two values that always change together: a torn store would break their relation.
        p.set_many({"WPNAV_SPEED": 10.0 + i % 1000, "WPNAV_RADIUS": 5.0 + i % 1000})
        if i == 20:
            print("writing", flush=True)
""")


@pytest.mark.slow    # a writer subprocess killed mid-burst
@pytest.mark.parametrize("delay_s", [0.0, 0.05, 0.13, 0.31])
def test_sigkill_during_a_burst_of_writes_leaves_a_valid_store(tmp_path, delay_s):
    definitions = core.PARAMS + (ParamDef("ZZ_UNUSED", ParamType.INT8, 0, 0, 1, "", "padding"),)
    writer = subprocess.Popen([sys.executable, "-c", WRITER, str(tmp_path)], stdout=subprocess.PIPE,
                              env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    try:
        assert writer.stdout.readline() == b"writing\n"      # at least 20 writes done, more under way
        time.sleep(delay_s)
        writer.send_signal(signal.SIGKILL)
        writer.wait(timeout=10)
    finally:
        writer.kill()
        writer.stdout.close()
    assert writer.returncode == -signal.SIGKILL
    p = boot(tmp_path, definitions)
    assert p.store.messages == []                            # nothing corrupt, nothing skipped
    assert not list(tmp_path.glob(f"{STORE_FILE}.*"))        # no temp litter, nothing moved aside
    assert p["WPNAV_SPEED"] - 10.0 == p["WPNAV_RADIUS"] - 5.0
    assert p["STAT_BOOTCNT"] == 2
