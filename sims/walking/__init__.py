"""The walking family (001): preview-ZMP walking of the servo humanoid and of Talos."""
