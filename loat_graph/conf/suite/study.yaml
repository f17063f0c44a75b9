# Training targets of the study: HOZ's 22 classes and the seen pickupable classes of `small`.
# The `small` suite's unseen classes are never trained on. Evaluation uses hoz22 and small.
name: study
targets: [AlarmClock, AluminumFoil, BaseballBat, BasketBall, Book, Boots, Bottle, Bowl, Box,
  CD, CellPhone, Chair, Cloth, CoffeeMachine, Cup, DeskLamp, Dumbbell, FloorLamp, Footstool,
  Fork, Fridge, GarbageCan, HandTowel, Kettle, Knife, Laptop, Lettuce, LightSwitch, Microwave,
  Mug, Newspaper, Pan, PaperTowelRoll, Pencil, PepperShaker, Pillow, Plate, Plunger, Pot, Potato,
  RemoteControl, SaltShaker, ScrubBrush, Sink, SoapBottle, Spatula, Spoon, SprayBottle, Statue,
  StoveBurner, TableTopDecor, TeddyBear, Television, TennisRacket, TissueBox, Toaster,
  ToiletPaper, Tomato, Towel, Vase, WateringCan, WineBottle]
unseen: []
