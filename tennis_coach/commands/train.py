"""`tennis-coach train`, `handedness train` and `contact train`: a model file and its card from
labelled clips, with the cross-validated figure printed."""

from __future__ import annotations

import argparse


def run(args: argparse.Namespace) -> None:
    """`tennis-coach train DATA -o MODEL`: the stroke classifier."""
    from tennis_coach.classify.training import TrainingOptions, train

    options = TrainingOptions(n_blocks=args.blocks, n_particles=args.particles,
                              n_iterations=args.iterations, cnn_epochs=args.cnn_epochs,
                              random_state=args.seed,
                              extra_shots=str(args.extra_shots) if args.extra_shots else None,
                              shots_per_match=args.shots_per_match)
    command = (f"tennis-coach train {args.data} -o {args.output} --blocks {args.blocks} "
               f"--particles {args.particles} --iterations {args.iterations} "
               f"--cnn-epochs {args.cnn_epochs} --seed {args.seed}"
               + (f" --extra-shots {args.extra_shots} --shots-per-match {args.shots_per_match}"
                  if args.extra_shots else ""))
    card = train(args.data, args.output, args.cache_dir, options, command,
                 progress=not args.quiet)
    cv = card["cv"]
    print(f"{card['data']['n_clips']} clips, {len(card['data']['classes'])} classes; "
          f"grouped {args.blocks}-fold CV accuracy {cv['accuracy']:.3f}"
          + ("" if cv["family_accuracy"] is None
             else f", 5 stroke families {cv['family_accuracy']:.3f}"))
    print(f"wrote {args.output} and its model card")


def run_hands(args: argparse.Namespace) -> None:
    """`tennis-coach handedness train LABELS -o MODEL`: the hand model."""
    from tennis_coach.classify.handedness import train_hand_model

    card = train_hand_model(args.labels, args.output, args.root, args.cache_dir,
                            _labels_command("handedness", args), progress=not args.quiet)
    print(f"{card['files']} files ({card['hands']['right']} right, {card['hands']['left']} "
          f"left); leave-one-group-out correct {card['leave_one_group_out']['correct']:.3f}")
    print(f"wrote {args.output} and its card")


def run_contacts(args: argparse.Namespace) -> None:
    """`tennis-coach contact train LABELS -o MODEL`: the contact model."""
    from tennis_coach.classify.contact import TOLERANCE_FRAMES, train_contact_model

    card = train_contact_model(args.labels, args.output, args.root, args.cache_dir,
                               _labels_command("contact", args), progress=not args.quiet)
    figure = card["leave_one_group_out"][f"within_{TOLERANCE_FRAMES}_frames"]
    print(f"{card['files']} files; leave-one-group-out: contact within {TOLERANCE_FRAMES} "
          f"frames of the label in {figure:.1%}")
    print(f"wrote {args.output} and its card")


def _labels_command(name: str, args: argparse.Namespace) -> str:
    """The command line a labels-trained model's card records."""
    return (f"tennis-coach {name} train {args.labels} -o {args.output}"
            + (f" --root {args.root}" if args.root else ""))
