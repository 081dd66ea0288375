"""The scenario files that ship with ehsa: the reference sets and the presets
(``src/ehsa/presets/``). Nothing here validates, so that listing them is quick."""

from importlib import resources

#: The reference set of each scenario kind.
REFERENCE_FILES = {"ehsa": "reference.toml", "mechanism": "reference-mechanism.toml"}


def preset_text(name: str) -> str:
    """The text of a preset (or reference) file."""
    return (resources.files("ehsa") / "presets" / f"{name}.toml").read_text(encoding="utf-8")


def presets() -> list[str]:
    """Names of the built-in scenarios: the paper's six cases and the load-sensitive one,
    and the friction bench's.

    Returns
    -------
    list of str
        For :func:`ehsa.load_scenario`; ``ehsa presets`` describes each.
    """
    return sorted(
        f.name.removesuffix(".toml")
        for f in (resources.files("ehsa") / "presets").iterdir()
        if f.name.endswith(".toml") and f.name not in REFERENCE_FILES.values()
    )


def preset_description(name: str) -> str:
    """The first comment line of a preset file: what the preset is."""
    return preset_text(name).splitlines()[0].lstrip("# ").strip()
