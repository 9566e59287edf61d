"""The split of an error into what repeats at every visit and what varies between visits."""

import numpy as np

from tactile_nlp.bench.revisits import contact_angles, repeated_part


def test_a_periodic_error_is_all_repeated_and_noise_is_all_varying() -> None:
    # four revolutions of 360 knots: an error that is a function of the contact's angle
    # (the same at every visit) plus white noise that differs between visits
    rng = np.random.default_rng(0)
    ang = np.tile(np.linspace(-np.pi, np.pi, 360, endpoint=False), 4)
    periodic = np.column_stack([np.sin(3 * ang), np.cos(ang)])
    noise = 0.1 * rng.standard_normal(periodic.shape)
    rep = repeated_part(ang, periodic + noise, bins=36)
    # the repeated part is the periodic error up to its variation within a 10-degree bin
    # and the noise's mean over 40 knots a bin
    assert np.sqrt(np.mean((rep - periodic) ** 2)) < 0.1
    vary = periodic + noise - rep
    assert abs(np.std(vary) - 0.1) < 0.1 * 0.5  # close to the noise's own spread
    assert np.corrcoef(vary[:, 0], noise[:, 0])[0, 1] > 0.6


def test_an_error_that_differs_each_revolution_is_not_repeated() -> None:
    # a constant error of +1 in the first two revolutions and -1 in the last two: the
    # mean over visits is zero, every bit of it varies between visits
    ang = np.tile(np.linspace(-np.pi, np.pi, 100, endpoint=False), 4)
    err = np.r_[np.ones(200), -np.ones(200)][:, None]
    assert np.allclose(repeated_part(ang, err, bins=20), 0.0)


def test_contact_angles_in_the_object_frame_and_missing_contacts() -> None:
    poses = np.array([[10.0, 0.0, np.pi / 2], [0.0, 5.0, 0.0]])
    contacts = np.array([[10.0, 3.0], [np.nan, np.nan]])
    ang = contact_angles(contacts, poses)
    # the contact is straight up in the world; turned by -90 degrees into the object frame
    assert np.isclose(ang[0], 0.0)
    assert np.isnan(ang[1])
    rep = repeated_part(ang, np.array([[2.0], [7.0]]))
    assert rep[0, 0] == 2.0 and rep[1, 0] == 0.0
