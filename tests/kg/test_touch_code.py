import pytest

from ccfg.kg import touch_code as tc


def test_paper_example_index_distal_trigger():
    code = tc.from_parts(["index.distal"])
    assert code == 1 << 3
    assert tc.to_text(code) == "000,100,000,000,000,0"
    assert tc.from_text("000,100,000,000,000,0") == 8


def test_bit_order_matches_hand_parts():
    assert tc.HAND_PARTS[:3] == ("thumb.distal", "thumb.middle", "thumb.proximal")
    assert tc.HAND_PARTS[12:15] == ("little.distal", "little.middle", "little.proximal")
    assert tc.HAND_PARTS[15] == "palm"
    assert tc.to_text(1 << 15) == "000,000,000,000,000,1"
    assert tc.to_text(0b111) == "111,000,000,000,000,0"


@pytest.mark.parametrize("code", [0, 1, 8, 0x8000, 0xFFFF, 0b1010_0101_1100_0011])
def test_round_trips(code):
    assert tc.from_text(tc.to_text(code)) == code
    assert tc.from_bits(tc.bits(code)) == code
    assert tc.from_parts(tc.to_parts(code)) == code
    assert all(((code >> i) & 1) == b for i, b in enumerate(tc.bits(code)))


def test_whole_finger_alias():
    assert tc.to_text(tc.from_parts(["middle", "palm"])) == "000,000,111,000,000,1"


@pytest.mark.parametrize("bad", [-1, 1 << 16, 1.5, True, "8"])
def test_invalid_codes(bad):
    with pytest.raises(tc.TouchCodeError):
        tc.validate(bad)


@pytest.mark.parametrize("bad", ["000,100,000,000,000", "000,100,000,000,000,2", "0001000000000000", ""])
def test_invalid_text(bad):
    with pytest.raises(tc.TouchCodeError):
        tc.from_text(bad)


def test_unknown_hand_part():
    with pytest.raises(tc.TouchCodeError, match="unknown hand part"):
        tc.from_parts(["pinky.distal"])
