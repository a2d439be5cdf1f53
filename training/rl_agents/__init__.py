"""Agents for the RL environment: stable-baselines3 training and evaluation."""
