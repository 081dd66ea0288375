"""What ehsa raises and warns about when the input is at fault."""


class ScenarioError(ValueError):
    """Bad input a user can fix. The message names the key, the value and what is
    allowed; several problems are joined by ``"; "`` so the message stays one line."""


class StabilityWarning(UserWarning):
    """A scenario that runs but whose step makes a law chatter (SPEC §4)."""
