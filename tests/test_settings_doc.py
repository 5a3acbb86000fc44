"""Every setting has its meaning and its range or choices, on its typed field and in docs/settings.md."""

import dataclasses
from pathlib import Path

from mtran_jax import settings, settings_doc


def test_every_setting_is_documented_once_and_the_page_is_in_step():
    keys = {f"{ns}.{k}" for ns, d in settings.defaults().items() for k in d}
    assert set(settings_doc.DOC) == keys  # none missing, none stale
    page = (Path(__file__).parent.parent / "docs" / "settings.md").read_text()
    assert page == settings.page(), "docs/settings.md: python -m mtran_jax.settings > docs/settings.md"
    ga = {f.name: f.metadata for f in dataclasses.fields(type(settings.typed(settings.defaults()).ga))}
    assert ga["s_rate"]["doc"] == settings_doc.DOC["ga.s_rate"] and ga["s_rate"]["range"] == "must be in (0, 1)"
    assert dataclasses.fields(type(settings.typed(settings.defaults()).sensory))[0].metadata["range"][0] == "none"
