"""The one settings object, read from ``DYNOLAB_*`` environment variables.

Nothing builds it at import time: ``create_app()`` does (or a test passes its
own, ``create_app(Settings(data_dir=tmp_path))``).
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from .files import private_dir, write_private
from .hardware_rigs.addresses import parse_entry

SECRET_FILE = "secret_key"
#: Kept apart from the token key: rotating that one (logging everyone out) must not redraw every variant.
VARIANT_KEY_FILE = "variant_key"


class Settings(BaseSettings):
    """Everything an operator may set; SI units in the names."""

    model_config = SettingsConfigDict(env_prefix="DYNOLAB_", extra="ignore")

    data_dir: Path = Field(Path("./var"), description="SQLite database, secret key and recordings live here.")
    host: str = Field("127.0.0.1", description="Interface `dynolab serve` binds; loopback unless told otherwise.")
    port: int = Field(8000, ge=0, le=65535)
    database_url: str | None = Field(None, description="SQLAlchemy URL; default sqlite in data_dir.")
    secret_key: SecretStr | None = Field(None, description="Keys token hashes; generated into data_dir if unset.")
    variant_key: SecretStr | None = Field(None, description="Keys each student's lab variant (HMAC); generated "
                                          "into data_dir if unset. Every worker of a server needs the same one.")
    demo: bool = Field(True, description="On first start (no users yet) create a demo course and accounts.")

    # 25 ms: a frame's oldest sample waits at most a tick, so this sets most of the stream latency;
    # shorter ticks cost server CPU per frame (200 streams: 46 % of a core at 25 ms, 35 % at 40 ms).
    tick_s: float = Field(0.025, gt=0.001, le=0.5, description="Scheduler period: every tick advances all rigs.")
    idle_timeout_s: float = Field(900.0, gt=0, description="A running rig nobody watches or touches stops after this.")
    max_live_per_student: int = Field(2, ge=0, description="Running rigs one student may have at once.")
    max_sessions_per_student: int = Field(20, ge=1, description="Sessions (running or not) one student may keep.")
    max_live_per_instructor: int = Field(20, ge=0, description="Running rigs one instructor may have at once.")
    max_live_total: int = Field(400, ge=1, description="Running rigs the whole server accepts.")
    max_recording_s: float = Field(3600.0, gt=0, description="A rig stops once its session has run this much "
                                   "simulated time, recorded or not (1 h recorded, the fractional rig: 0.37 GB at "
                                   "1 kHz, 3.7 GB at 10 kHz; the dynamic rig: 4.9 GB at 10 kHz).")
    history_s: float = Field(30.0, gt=0, description="Newest samples each session keeps in memory for its plots "
                             "and streams, recording or not (the bench's longest plot window is 30 s).")
    history_max_bytes: int = Field(8 * 1024**2, ge=1024, description="At most this much of them per session "
                                   "(1 kHz, 21 columns: 30 s is 5 MB; at 10 kHz the history is shorter).")
    storage_quota_per_student_bytes: int = Field(2 * 1024**3, ge=0, description="Recorded bytes one student "
                                                 "may keep (0: no quota); 200 students fit a 500 GB disk.")
    disk_free_floor_bytes: int = Field(1024**3, ge=0, description="No rig may start while the data directory's "
                                       "disk has less free than this (507).")
    disk_reserve_bytes: int = Field(64 * 1024**2, ge=0, description="Held in data_dir/disk-reserve and given "
                                    "to the database when a recording meets a full disk, so logins go on.")
    max_rc_memory_samples: int = Field(1 << 16, ge=2, description="Longest repetitive-control memory (period / "
                                       "sample period) a live rig may ask for; it costs 8 bytes a sample.")
    min_sample_period_s: float = Field(1.0e-4, gt=0, description="Fastest control rate a live session may ask for.")
    stream_max_lag_s: float = Field(5.0, gt=0, description="A stream further behind than this skips to the newest "
                                    "data; the skipped count is the frame's gap.")
    stream_resume_max_s: float = Field(60.0, ge=0, description="A client resuming from an old index catches up "
                                       "losslessly on at most this much backlog (s) before the lag rule applies.")
    stream_frame_max_samples: int = Field(5000, ge=10, description="Most samples in one stream frame.")
    stream_compression: bool = Field(False, description="permessage-deflate on WebSockets: a third of the bytes "
                                     "for far more server CPU; worth it only for students on slow links.")
    max_streams_per_user: int = Field(10, ge=1, description="Open WebSockets (streams and 3D views) one user may "
                                      "have at once; the next is closed with 4429.")
    max_streams_per_session: int = Field(6, ge=1, description="Open WebSockets on one session at once.")
    ws_max_message_bytes: int = Field(65536, ge=1024, description="Largest message a client may send on a "
                                      "WebSocket (the stream takes none, the 3D view small ones); larger: 1009.")
    ws_send_buffer_bytes: int = Field(131072, ge=0, description="Kernel send buffer of each WebSocket (0: the "
                                      "OS's, which grows to ~4 MB for a client that does not read).")
    ws_stall_timeout_s: float = Field(10.0, gt=0, description="A WebSocket whose client has read nothing for "
                                      "this long while its buffer is full is dropped.")
    recording_fsync_s: float = Field(0.0, ge=0, description="fsync recordings this often (0: never; the OS "
                                     "keeps what was written if only the server dies).")

    # Students' own controllers: each loaded one is a sandboxed interpreter (~30 MB with numpy) on a slot,
    # a host uid of its own; a stopped rig's gives its slot back, and its code starts again on Run.
    sandbox_slots: int = Field(256, ge=1, le=4096, description="Sandbox slots the live bench draws on, each its "
                               "own host uid from sandbox_uid_base on; grading uses the launcher's own (256 from "
                               "uid 60000, same lock directory): one pool unless these three change.")
    sandbox_uid_base: int = Field(60000, ge=1000, le=2**31 - 5000, description="Host uid of the first sandbox "
                                  "slot; no one else may run as these uids (their processes are killed).")
    sandbox_lock_dir: Path | None = Field(None, description="The slots' lock files (default: dynolab-sandbox-"
                                          "slots in the temp directory); servers sharing the uids share it.")
    bench_sandboxes: int = Field(64, ge=0, description="Students' own controllers holding a sandbox at once; "
                                 "the other slots are left to grading.")
    max_sandboxes_per_student: int = Field(3, ge=1, description="Sandboxes one student's controllers hold at "
                                           "once; loading or running one more lets go of their longest-stopped.")
    sandbox_idle_s: float = Field(120.0, gt=0, description="A stopped rig's controller gives its sandbox back "
                                  "after this; its code stays loaded and starts afresh on Run.")

    # Hardware rigs: half-hour slots on a fixed grid (a lab's usual stretch at the bench).
    rig_slot_s: float = Field(1800.0, ge=1.0, le=86400.0, description="Length of one booking slot of a "
                              "hardware rig; slots start at whole multiples of it (UTC).")
    rig_booking_horizon_s: float = Field(7 * 86400.0, gt=0, description="How far ahead a hardware rig's "
                                         "slots may be booked.")
    rig_bookings_per_student: int = Field(2, ge=1, description="Slots of one hardware rig a student may hold "
                                          "at once (the current one and those to come).")
    rig_unwatched_stop_s: float = Field(30.0, gt=0, description="A hardware rig whose student's last page "
                                        "has gone for this long is stopped (motor off, brake released).")
    # None: the hardware layer's own (the board's watchdog 50 ms, the server's link timeout 100 ms). Longer
    # only where the board shares its CPU, as the emulator does on a loaded laptop or a CI machine.
    rig_link_timeout_s: float | None = Field(None, gt=0, le=5.0, description="A silence on a board's link this "
                                             "long, either way, stops the rig: the board's watchdog (no command) "
                                             "and the server's timeout (no sensor frame). Unset: 50 ms and 100 ms.")
    # Empty: USB serial boards and the emulator's pty only. pyserial would open anything it is given (the
    # server's own port, :22, /dev/tty), so a socket is accepted only where the operator says a board is.
    rig_allowed_addresses: Annotated[list[str], NoDecode] = Field(
        [], description="Where else a hardware rig's board may be (comma-separated): `host:port`, "
        "`host:low-high` or a device path; USB serial devices (/dev/serial/by-id/…, /dev/ttyUSB*, "
        "/dev/ttyACM*) and the emulator's --pty link are accepted without it.")

    # One process per core is the most that helps; the default leaves the other core to the live rigs.
    grading_workers: int = Field(1, ge=0, description="Grading processes the server starts (embedded queue); "
                                 "0: none (`dynolab worker` processes grade instead).")
    grading_queue: Literal["embedded", "procrastinate"] = Field(
        "embedded", description="embedded: the server's own worker processes poll the submissions table; "
        "procrastinate: jobs on the PostgreSQL of database_url, run by `dynolab worker` on any machine.")
    grading_lease_s: float = Field(120.0, gt=0, description="A grade not written this long after its worker "
                                   "took it is taken as the worker's death, and the submission is graded again.")
    grading_poll_s: float = Field(0.1, gt=0, description="How often an idle embedded worker looks for work.")

    token_ttl_s: float = Field(8 * 3600.0, gt=0, description="Lifetime of a login cookie or bearer token.")
    ws_ticket_ttl_s: float = Field(30.0, gt=0, le=300.0, description="Lifetime of a one-use WebSocket ticket "
                                   "(POST /api/v1/auth/ws-ticket), the way a script's socket authenticates "
                                   "without its bearer in the URL.")
    cookie_secure: bool = Field(False, description="Mark cookies Secure (set when served over HTTPS).")
    allowed_hosts: Annotated[list[str], NoDecode] = Field(
        ["localhost", "127.0.0.1", "::1"], description="Host header values (comma-separated, port ignored) the "
        "server answers; any other is refused with 400, against DNS rebinding. `*` allows any.")

    # An argon2 check keeps 4 threads (its lanes) busy for ~100 ms and takes 64 MiB: more checks at once
    # than the cores can run only queue in the OS, and starve the event loop that answers everyone else.
    login_hash_concurrency: int | None = Field(None, ge=1, description="Password checks run at once "
                                               "(default: the machine's cores / the hash's 4 lanes, at least 1).")
    login_queue_max: int = Field(200, ge=0, description="Logins waiting for a password check; one more is "
                                 "answered 503 with Retry-After.")
    login_queue_max_wait_s: float = Field(30.0, gt=0, description="Longest wait (at the current rate of "
                                          "checks) a login is let into the queue for; beyond it 503 with "
                                          "Retry-After, so nobody waits minutes unanswered.")
    login_window_s: float = Field(60.0, gt=0, description="Window of the failed-login limits; the longest a "
                                  "limit holds.")
    login_max_failures_per_account: int = Field(10, ge=1, description="Failed logins of one account in a "
                                                "window before it answers 429.")
    login_max_failures_per_address: int = Field(50, ge=1, description="Failed logins from one client address "
                                                "in a window before it answers 429.")
    # A class's storm mistypes a few dozen passwords; a flood's failures beyond this cost a read, not a check,
    # so the cores stay with the logged-in and the returning students.
    login_max_anonymous_failures: int = Field(100, ge=1, description="Failed logins without a device token, "
                                              "over all accounts and addresses, in a window before every "
                                              "such login answers 429 (logins with one go on).")
    login_max_failures_per_device: int = Field(5, ge=1, description="Failed logins with one device token in a "
                                               "window before it is locked (its logins count as anonymous).")
    login_device_ttl_s: float = Field(120 * 86400.0, gt=0, description="Lifetime of a device token (a term): "
                                      "a login with it skips the anonymous queue and limits.")

    @field_validator("allowed_hosts", "rig_allowed_addresses", mode="before")
    @classmethod
    def _split_hosts(cls, value: object) -> object:
        if isinstance(value, str):
            return [h.strip() for h in value.split(",") if h.strip()]
        return value

    @field_validator("rig_allowed_addresses")
    @classmethod
    def _rig_addresses(cls, value: list[str]) -> list[str]:
        for entry in value:
            parse_entry(entry)  # its ValueError says what an entry looks like
        return value

    @property
    def db_url(self) -> str:
        """The database URL, once :meth:`resolved` has filled in the default."""
        if self.database_url is None:
            raise RuntimeError("Settings.resolved() first: the database URL defaults to data_dir")
        return self.database_url

    @property
    def secret(self) -> str:
        """The key of the token hashes, once :meth:`resolved` has made or read it."""
        if self.secret_key is None:
            raise RuntimeError("Settings.resolved() first: the secret key is kept in data_dir")
        return self.secret_key.get_secret_value()

    @property
    def variants_key(self) -> bytes:
        """The key of the variant draws, once :meth:`resolved` has made or read it."""
        if self.variant_key is None:
            raise RuntimeError("Settings.resolved() first: the variant key is kept in data_dir")
        return self.variant_key.get_secret_value().encode()

    def resolved(self) -> Settings:
        """A copy with data_dir made absolute and created, the database URL and the keys filled in."""
        data_dir = private_dir(self.data_dir.expanduser().resolve())
        private_dir(data_dir / "recordings")
        url = self.database_url or f"sqlite:///{data_dir / 'dynolab.sqlite3'}"
        secret = self.secret_key or SecretStr(_persisted_secret(data_dir / SECRET_FILE))
        variant = self.variant_key or SecretStr(_persisted_secret(data_dir / VARIANT_KEY_FILE))
        return self.model_copy(update={"data_dir": data_dir, "database_url": url, "secret_key": secret,
                                       "variant_key": variant})

    @property
    def hash_concurrency(self) -> int:
        from .security import HASH_THREADS

        return self.login_hash_concurrency or max(1, (os.cpu_count() or 1) // HASH_THREADS)

    @property
    def recordings_dir(self) -> Path:
        return self.data_dir / "recordings"


def _persisted_secret(path: Path) -> str:
    if path.exists():
        os.chmod(path, 0o600)  # a key written by an older version may be 0644
        return path.read_text().strip()
    key = secrets.token_urlsafe(32)
    # O_EXCL: two servers starting at once must not write different keys.
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        return path.read_text().strip()
    os.close(fd)
    write_private(path, key + "\n")
    return key
