"""Talking to a Label Studio server through label-studio-sdk. The API key comes from the
environment only and never appears in messages; nor does a password written into the URL."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from typing import Any

import httpx
from label_studio_sdk import LabelStudio
from label_studio_sdk.core.api_error import ApiError

from ommdb_label.errors import StudioError


def shown(url: str) -> str:
    """The URL as messages name it: without a `user:password@` part, with a scheme or not."""
    return re.sub(r"^((?:[A-Za-z][A-Za-z0-9+.-]*:)?//)?[^/?#]*@", r"\1", url)


def connect(url: str | None) -> tuple[LabelStudio, str]:
    """The client, and the URL as messages name it (`shown`)."""
    url = (url or os.environ.get("LABEL_STUDIO_URL") or "").rstrip("/")
    key = os.environ.get("LABEL_STUDIO_API_KEY")
    if not url:
        raise StudioError("no Label Studio URL; pass --url or set LABEL_STUDIO_URL")
    if not key:
        raise StudioError(
            "no API key; set LABEL_STUDIO_API_KEY (a legacy or personal access token)"
        )
    client = LabelStudio(base_url=url, api_key=key, timeout=30)
    name = shown(url)
    call(name, lambda: client.users.whoami())
    return client, name


def call(url: str, action):
    """Run an SDK call, turning transport and HTTP failures into one-line StudioErrors."""
    try:
        return action()
    except ApiError as e:
        if e.status_code in (401, 403):
            raise StudioError(
                f"{url}: key refused (HTTP {e.status_code}); check LABEL_STUDIO_API_KEY"
            ) from e
        raise StudioError(
            f"{url}: request failed (HTTP {e.status_code}: {str(e.body)[:200]})"
        ) from e
    except (httpx.HTTPError, httpx.InvalidURL, OSError) as e:
        raise StudioError(
            f"{url}: cannot reach Label Studio ({type(e).__name__}); is it running?"
        ) from e


@dataclass
class Project:
    id: int
    title: str


def ensure_project(client: LabelStudio, url: str, title: str, config: str, rules: str) -> Project:
    """The project titled `title`, created or updated to the current config and rules."""
    settings = {"label_config": config, "expert_instruction": rules, "show_instruction": True}
    for p in call(url, lambda: list(client.projects.list(title=title))):
        if p.title == title:
            call(url, lambda pid=p.id: client.projects.update(id=pid, **settings))
            return Project(p.id, title)
    created = call(url, lambda: client.projects.create(title=title, **settings))
    return Project(created.id, title)


def project_tasks(client: LabelStudio, url: str, project: Project) -> list[Any]:
    return call(url, lambda: list(client.tasks.list(project=project.id, fields="all")))


def user_names(client: LabelStudio, url: str) -> dict[int, str]:
    """User id -> the name labels are stored under: the email, else the user name."""
    return {
        u.id: name
        for u in call(url, lambda: list(client.users.list()))
        if (name := u.email or u.username)
    }
