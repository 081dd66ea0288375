"""What ehsa raises and warns about when the input is at fault."""


class ScenarioError(ValueError):
    """Bad input a user can fix. The message names the key, the value and what is
    allowed; several problems are joined by ``"; "`` so the message stays one line.

    ``argument`` names the Python argument at fault when it is not a scenario key
    (``models``, ``chunk``…): the message then starts with it, and the command line
    shows the option it came from in its place."""

    def __init__(self, message: str, argument: str | None = None):
        super().__init__(message)
        self.argument = argument


class StabilityWarning(UserWarning):
    """A scenario that runs but whose step makes a law chatter
    (docs: theory/stepping, the hyperviscous law)."""


def argument_error(argument: str, value, allowed: str) -> ScenarioError:
    """``ScenarioError("argument = value: allowed")`` for a function argument."""
    return ScenarioError(f"{argument} = {value!r}: {allowed}", argument)


def finite_positive(argument: str, value, unit: str) -> float:
    """``value`` as a float if it is a finite number > 0, else the error naming it."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise argument_error(argument, value, f"must be a finite number > 0 [{unit}]") from None
    if isinstance(value, bool) or not 0 < number < float("inf"):
        raise argument_error(argument, value, f"must be a finite number > 0 [{unit}]")
    return number
