"""The hand and contact models `analyze`, the reference build and a batch worker run beside the
stroke model, from what a caller gives for each."""

from __future__ import annotations

from typing import Any

from tennis_coach.classify.contact import ContactModel, load_contact_model
from tennis_coach.classify.handedness import HandModel, load_hand_model


def helper_models(hand_model: Any = None, contact_model: Any = None
                  ) -> tuple[HandModel | None, ContactModel | None]:
    """The hand and contact models from what is given for each: the model, its file, None for
    the shipped one, or False for none (then None)."""

    def resolve(given: Any, kind: type, load: Any) -> Any:
        return None if given is False else given if isinstance(given, kind) else load(given)

    return (resolve(hand_model, HandModel, load_hand_model),
            resolve(contact_model, ContactModel, load_contact_model))
