"""Test plumbing: the repository root, and `async def` tests in a fresh event loop with a time limit."""

from __future__ import annotations

import asyncio
import inspect
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
ASYNC_TEST_LIMIT_S = 30.0  # a hung driver fails its test instead of hanging the suite


@pytest.fixture
def root() -> pathlib.Path:
    return ROOT


@pytest.hookimpl(tryfirst=True)
def pytest_pyfunc_call(pyfuncitem):
    if not inspect.iscoroutinefunction(pyfuncitem.obj):
        return None
    kwargs = {name: pyfuncitem.funcargs[name] for name in pyfuncitem._fixtureinfo.argnames}
    asyncio.run(asyncio.wait_for(pyfuncitem.obj(**kwargs), ASYNC_TEST_LIMIT_S))
    return True
