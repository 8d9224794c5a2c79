"""What a person looks at: figures, the rescue animation, Rerun recordings and replays."""
