"""The relevance prompt and the strict parser of its answers."""

from __future__ import annotations

import pytest

from loat_graph.affinity.prompt import MalformedAnswerError, build_messages, parse_answer

OBJECTS = ["Fridge", "CounterTop", "Toilet"]


def test_messages_name_target_and_every_object():
    sys_msg, user = build_messages("CoffeeMachine", OBJECTS)
    assert sys_msg["role"] == "system" and user["role"] == "user"
    assert "looking for a coffee machine (category CoffeeMachine)" in user["content"]
    assert "- CounterTop: countertop\n" in user["content"]
    assert '{"relevant": [...]}' in user["content"]


@pytest.mark.parametrize(
    "text, expected",
    [
        ('{"relevant": ["Fridge", "CounterTop"]}', {"Fridge", "CounterTop"}),
        ('```json\n{"relevant": []}\n```', set()),
    ],
)
def test_parse_good(text, expected):
    assert parse_answer(text, "Apple", OBJECTS) == expected


@pytest.mark.parametrize(
    "text, match",
    [
        ("Sure! The fridge.", "is not JSON"),
        ('["Fridge"]', "is not an object"),
        ('{"relevant": "Fridge"}', "is not an object"),
        ('{"relevant": [1]}', "must list category names"),
        ('{"relevant": ["Fridge", "Spaceship"]}', r"not asked about: \['Spaceship'\]"),
    ],
)
def test_parse_malformed(text, match):
    with pytest.raises(MalformedAnswerError, match=match):
        parse_answer(text, "Apple", OBJECTS)
