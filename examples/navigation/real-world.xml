<!-- Thesis §7.3.3 in simulation: the network of navigation-real.xml (13-40-4) driving the
     80 m corridor of Fig. 41 (corridor-80m) with the sim-to-real model on: sonar noise and
     dropouts, specular reflection beyond 60 degrees from a wall normal, the 10 Hz sensor
     period, one period of command latency, the 0.3 m/s speed limit. Evolve with
     examples/thesis/navigation-real.xml, drive the champion with this file:
     python bench/real_world.py (docs/navigation.md). -->
<controller epochs='200'>
  <robotserver host='localhost'
               port='7020'
               time='200'
               bumpers='4'
               maxspeed='200'
               sonarrange='100'
               closehighmeasurements='false'
               enablelog='false'
               collideanddie='false'
               sonarcount='9'
               world='corridor-80m'
               sonarnoise='0.02'
               sonardropout='0.02'
               sonarcriticalangle='60'
               sensorperiod='0.1'
               commandlatency='1'
               speedlimit='0.3'/>
  <senmp configs='48'
         offsetsigma='0.050'
         normalizephase='true'
         normalizefeedback='false'
         normalizetau='false'
         resetactionpotential='false'
         locksigma='false'
         enablenodeoutputlog='false'
         enablenodeactionpotentiallog='false'>
    <neuralnetwork format='1' biasnodes='0'>
      <layer id='0' size='13' type='input' function='linear' time='0' />
      <layer id='1' size='40' function='pulsed' time='2' />
      <layer id='2' size='4' type='output' function='pulsed' time='4' />
      <connection from='0' to='1,2' function='forward,recurrent'
                  time='1,5' />
      <connection from='1' to='2' function='forward,recurrent'
                  time='3,5' />
      <connection from='0' to='0' function='recurrent'
                  time='5'/>
      <connection from='1' to='1' function='recurrent'
                  time='5'/>
      <connection from='2' to='2' function='recurrent'
                  time='5'/>
      <interval id='forward' begin='0' end='4' />
      <interval id='recurrent' begin='5' end='5' />
    </neuralnetwork>
  </senmp>
</controller>
