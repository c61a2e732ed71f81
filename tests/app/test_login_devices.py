"""Device tokens (issue 20, item 1): a browser or script that has logged in before is not locked out by others.

An account's failure lock and the anonymous budget hold for anonymous logins
only; a login with this account's device token goes on, and its own failures
lock that token alone. On SQLite and PostgreSQL.
"""

from __future__ import annotations

import time

import httpx

from app import devices

SERVER_SETTINGS = {"login_max_failures_per_account": 3, "login_max_failures_per_device": 2}


def _token(live, name: str, password: str, device: str | None = None, **headers: str) -> httpx.Response:
    with live.client() as c:
        form = {"username": name, "password": password} | ({"device_token": device} if device else {})
        return c.post("/auth/token", data=form, headers=headers)


def _lock(live, name: str) -> None:
    """Someone else's wrong passwords until the account's lock holds."""
    codes = [_token(live, name, "wrong-guess").status_code for _ in range(3)]
    assert codes == [401] * 3 and _token(live, name, live.password).status_code == 429


def test_a_scripts_device_token_gets_its_account_past_the_lock_and_no_other(live_server):
    live = live_server
    owner, other = live.add_user("owner"), live.add_user("other")
    first = _token(live, owner, live.password).json()
    device, others_device = first["device_token"], _token(live, other, live.password).json()["device_token"]
    _lock(live, owner)
    # The owner's script, with its device token as a form field or a header, gets in; each answer renews it.
    by_form = _token(live, owner, live.password, device)
    assert by_form.status_code == 200, by_form.text
    by_header = _token(live, owner, live.password, **{devices.DEVICE_HEADER: by_form.json()["device_token"]})
    assert by_header.status_code == 200, by_header.text
    # Another account's token, a forged one and none are anonymous: the lock holds for them.
    nonce, expires, _ = device.split(".", 1)[1].rsplit(".", 2)
    forged = f"d1.{nonce}.{int(expires) + 86400}.{'0' * 64}"
    for token in (others_device, forged, "not-a-device-token", None):
        refused = _token(live, owner, live.password, token)
        assert refused.status_code == 429, (token, refused.text)


def test_a_device_token_is_locked_by_its_own_failures_not_the_account(live_server):
    live = live_server
    name = live.add_user("fumbler")
    device = _token(live, name, live.password).json()["device_token"]
    assert [_token(live, name, "typo", device).status_code for _ in range(2)] == [401, 401]
    # Those two counted against the token, not the account: three anonymous failures are still checked (401).
    assert [_token(live, name, "typo").status_code for _ in range(3)] == [401] * 3
    # Now the account is locked, and the token, locked by its own failures, no longer gets past it.
    assert _token(live, name, live.password, device).status_code == 429
    # A device that logs in anew, on a fresh account, gets a token of its own.
    fresh = live.add_user("fresh")
    renewed = _token(live, fresh, live.password, device)
    assert renewed.status_code == 200 and renewed.json()["device_token"] != device


def test_a_browser_keeps_its_device_cookie_across_logouts(live_server):
    live = live_server
    name = live.add_user("browser")
    with live.client() as browser:
        r = browser.post("/auth/login", json={"username": name, "password": live.password})
        assert r.status_code == 200
        cookie = r.headers.get_list("set-cookie")
        device_cookie = next(h for h in cookie if h.startswith(devices.DEVICE_COOKIE + "="))
        assert "HttpOnly" in device_cookie and "Path=/api/v1/auth" in device_cookie, device_cookie
        assert "device" not in r.text  # the page's script never sees it
        csrf = r.json()["csrf_token"]
        assert browser.post("/auth/logout", headers={"X-CSRF-Token": csrf}).status_code == 204
        _lock(live, name)
        # The next morning, the same browser: in, while the account is locked for everyone else.
        again = browser.post("/auth/login", json={"username": name, "password": live.password})
        assert again.status_code == 200, again.text
    with live.client() as elsewhere:
        assert elsewhere.post("/auth/login", json={"username": name, "password": live.password}).status_code == 429


def test_anonymous_failures_share_one_budget_and_known_devices_go_on(start_live, make_settings, tmp_path):
    live = start_live(make_settings(tmp_path, login_max_anonymous_failures=4))
    regular = live.add_user("regular")
    device = _token(live, regular, live.password).json()["device_token"]
    # Four wrong guesses, each at another account from another address, spend the budget of all anonymous logins.
    for k in range(4):
        transport = httpx.HTTPTransport(local_address=f"127.30.0.{k + 1}")
        with httpx.Client(base_url=live.api, transport=transport, timeout=20.0) as c:
            assert c.post("/auth/token", data={"username": f"nobody-{k}", "password": "guess"}).status_code == 401
    newcomer = live.add_user("newcomer")
    refused = _token(live, newcomer, live.password)
    assert refused.status_code == 429 and 1 <= int(refused.headers["Retry-After"]) <= 60, refused.text
    assert _token(live, regular, live.password, device).status_code == 200


def test_a_device_token_expires_and_names_its_account():
    now = time.time()
    token = devices.issue("server-secret", "ada", ttl_s=60.0, now_s=now)
    assert devices.verify("server-secret", "ada", token, now + 59) is not None
    assert devices.verify("server-secret", "ada", token, now + 61) is None
    assert devices.verify("server-secret", "bob", token, now) is None
    assert devices.verify("another-secret", "ada", token, now) is None
