"""Search at decision time as every world kind's commands offer it (``--search``; ``deepcov.eval.search``)."""

from __future__ import annotations

from deepcov.util.errors import UsageError


def searched(policy, spec, world=None, option: str = "--search"):
    """``Search(q_function(policy), spec)``; UsageError (one line) for a policy without Q-values (a planner) or a
    spec that ``world`` (when given) cannot take (``mirror`` outside the 2D world)."""
    from deepcov.eval.search import Search, q_function

    try:
        search = Search(q_function(policy), spec)
        if world is not None:
            search.check(world)
        return search
    except ValueError as err:
        raise UsageError(f"{option} {spec}: {err}") from None


def searched_entrants(policies: dict, specs, world=None) -> dict:
    """``policies`` (label -> policy) and, after each, one ``label + search SPEC`` entrant per spec."""
    out = {}
    for label, policy in policies.items():
        out[label] = policy
        for spec in specs or ():
            out[f"{label} + search {spec}"] = searched(policy, spec, world)
    return out


def search_fields(policy) -> dict:
    """A summary's or row's search fields: ``search`` (the spec, None for a policy that does not search) and, for
    a search, its planning time (``ms_per_case``, ``ms_per_decision``)."""
    from deepcov.eval.search import Search

    if not isinstance(policy, Search):
        return {"search": None}
    return {"search": str(policy.spec), **policy.times()}
